"""TaPA-Bench's own cost: ground truth over the bus, and judging plans.

    .venv/bin/python benchmarks/eval_bench.py [--repeats 5]

Starts a Zenoh router (in this process) and a real ``tapa-sim serve``, then measures:

- truth: one ``tapa/sim/<scene>/truth`` request per validation scene (20), cold;
- judge: every validation reference plan (66) judged from its text (parse + execute + goals),
  ``--repeats`` times; milliseconds per plan (median, p90) and plans per second;
- the same for prose plans without Target clauses (the parser then searches the sentence for any
  of the ~400 vocabulary names), the slow path of the judge.

The paper's tables themselves come from ``tapa-eval compare`` against a running stack, e.g.
``tapa up && tapa-eval compare --tasks eval/tasks/validation.jsonl --out benchmarks/results/eval``.
The machine is shared: medians and ratios; load averages are recorded.
Writes benchmarks/results/eval_judge.json.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

from tapa_eval.judge import judge
from tapa_eval.remote import Remote
from tapa_eval.tasks import load_tasks, read_references, reference_path
from tapa_shared import bus
from tapa_shared.config import BusConfig, RouterConfig
from tapa_shared.plans import format_plan

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "eval" / "tasks" / "validation.jsonl"
RESULTS = ROOT / "benchmarks" / "results" / "eval_judge.json"


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))]


def prose(text: str) -> str:
    """The same plan without its Target clauses."""
    return "\n".join(line.split(" (Target:")[0] for line in text.splitlines())


def time_judging(tasks, plans, truth, repeats: int) -> dict[str, float]:
    per_plan = []
    for _ in range(repeats):
        for task in tasks:
            scene = truth[task.scene]
            t = time.perf_counter()
            judge(task, plans[task.id], scene.objects, scene.room)
            per_plan.append(time.perf_counter() - t)
    return {
        "plans": len(per_plan),
        "median_ms": round(1000 * statistics.median(per_plan), 3),
        "p90_ms": round(1000 * pct(per_plan, 90), 3),
        "plans_per_s": round(len(per_plan) / sum(per_plan), 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with socket.socket() as probe:  # a free loopback port for the router
        probe.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{probe.getsockname()[1]}"
    router = bus.open_router(RouterConfig(listen=[endpoint]))
    env = dict(os.environ, TAPA_BUS_CONNECT=endpoint)
    sim = subprocess.Popen(
        [str(Path(sys.executable).parent / "tapa-sim"), "serve", "--id", "eval-bench"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        tasks, _ = load_tasks(TASKS)
        refs, _ = read_references(reference_path(TASKS).read_text())
        with Remote(BusConfig(connect=[endpoint])) as remote:
            live = bus.LiveSet(remote.session, "tapa/alive/sim/*")
            assert live.wait_for(lambda keys: bool(keys), 60), "the simulator did not come up"
            live.close()
            truth, fetch = {}, []
            for scene in sorted({t.scene for t in tasks}):
                t = time.perf_counter()
                truth[scene] = remote.truth(scene)
                fetch.append(time.perf_counter() - t)
        text = {task_id: format_plan(steps) for task_id, steps in refs.items()}
        results = {
            "load_avg": os.getloadavg(),
            "truth": {
                "scenes": len(fetch),
                "median_ms": round(1000 * statistics.median(fetch), 2),
                "max_ms": round(1000 * max(fetch), 2),
                "objects_per_scene": round(statistics.fmean(len(s.objects) for s in truth.values()), 1),
            },
            "judge_target_clauses": time_judging(tasks, text, truth, args.repeats),
            "judge_prose": time_judging(tasks, {k: prose(v) for k, v in text.items()}, truth, args.repeats),
        }
    finally:
        sim.terminate()
        sim.wait(10)
        router.close()
    print(json.dumps(results, indent=2))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}", file=sys.stderr)


if __name__ == "__main__":
    main()
