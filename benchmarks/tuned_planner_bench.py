"""TaPA-Bench on the validation and test tasks: the untuned vs the tuned planner, steps checked or not.

Starts its own router, simulator and planner (and, for explored lists, explorer and detector)
as real processes on a free loopback port, then runs ``tapa-eval run`` for each configuration:
model (untuned: SmolLM2 with the planner's few-shot prompt; tuned: SmolLM2 + the shipped LoRA
adapter, no few-shot) x verified decoding on/off (off: the planner runs with
``verify_resamples = 0``, which keeps every decoded step: the unverified plan) x grammar on/off x
object list (ground truth; block-wise exploration with ``--explore``) x task split (validation,
and the test split that is never used for training or choosing a recipe). Besides the judge's
summary, each row has the success on compound tasks (tag ``compound``) and the median seconds
per plan. Prints a table and writes benchmarks/results/tuned_planner.json.

    .venv/bin/python benchmarks/tuned_planner_bench.py [--explore] [--limit N] [--models tuned]
        [--splits validation,test] [--verify on,off] [--grammar on,off] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SPLITS = {"validation": ROOT / "eval/tasks/validation.jsonl", "test": ROOT / "eval/tasks/test.jsonl"}
# The planner's shipped models: the base model gets two few-shot examples, the tuned one none (its default).
MODELS = {"untuned": {"TAPA_PLANNER_MODEL": "smollm2-135m"}, "tuned": {"TAPA_PLANNER_MODEL": "tapa-smollm2-135m"}}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(name: str, args: list[str], env: dict, logs: Path) -> subprocess.Popen:
    log = open(logs / f"{name}.log", "wb")
    return subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def wait_alive(endpoint: str, services: list[str], timeout: float = 180.0) -> None:
    from tapa_shared import bus
    from tapa_shared.config import BusConfig

    session = bus.open_session(BusConfig(connect=[endpoint]), "bench")
    live = bus.LiveSet(session, "tapa/alive/**")
    try:
        if not live.wait_for(lambda keys: all(any(f"/{s}/" in k for k in keys) for s in services), timeout):
            raise TimeoutError(f"not alive after {timeout}s: {services} (have {sorted(live.keys())})")
    finally:
        live.close()
        session.close()


def run_eval(env: dict, tasks: Path, objects: str, grammar: bool, out: Path, limit: int | None) -> dict:
    args = [str(BIN / "tapa-eval"), "run", "--tasks", str(tasks), "--objects", objects, "--planner", "bus",
            "--grammar" if grammar else "--no-grammar", "--out", str(out), "--json"]  # fmt: skip
    if limit:
        args += ["--limit", str(limit)]
    done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"tapa-eval failed: {done.stderr[-2000:]}")
    results = json.loads(done.stdout)
    results["summary"]["extra"] = extra_columns(tasks, results)
    return results


def extra_columns(tasks: Path, results: dict) -> dict:
    """Success on the compound tasks (their ``tags``) and the median plan time, from a run's results."""
    from tapa_eval.tasks import load_tasks

    compound_ids = {t.id for t in load_tasks(tasks)[0] if "compound" in t.tags and not t.infeasible}
    compound = [v["success"] for v in results["tasks"] if v["id"] in compound_ids]
    plan_s = sorted(t["plan"] for t in results["timings"]["per_task"].values())
    return {
        "compound_n": len(compound),
        "compound_success_rate": round(sum(compound) / len(compound), 6) if compound else None,
        "plan_p50_s": plan_s[len(plan_s) // 2] if plan_s else None,
    }


ROOMS = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")


def row(label: str, s: dict) -> str:
    """One Table-1 style line: success per room type (%), room average, hallucination and counterfactual shares."""
    rooms = " ".join(f"{100 * s['per_room'].get(r, {}).get('success_rate', 0.0):6.2f}" for r in ROOMS)
    extra = s.get("extra", {})
    compound = extra.get("compound_success_rate")
    return (
        f"{label:<58} {rooms}  avg {100 * s['room_avg_success_rate']:6.2f}  "
        f"reach {100 * s.get('room_avg_reach_success_rate', 0.0):6.2f}  "
        f"halluc {100 * s['hallucination_rate']:5.1f}  counterf {100 * s['counterfactual_rate']:5.1f}  "
        f"compound {'  –  ' if compound is None else f'{100 * compound:5.1f}'}  "
        f"p50 {extra.get('plan_p50_s') or 0:5.2f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--explore", action="store_true", help="also the block-wise explored object lists")
    ap.add_argument("--limit", type=int, default=None, help="only the first N tasks")
    ap.add_argument("--models", default="untuned,tuned")
    ap.add_argument("--splits", default="validation,test", help="task files: validation, test")
    ap.add_argument("--verify", default="on,off", help="verified decoding: on, off (verify_resamples = 0)")
    ap.add_argument("--grammar", default="on,off")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "tuned_planner.json")
    args = ap.parse_args()
    work = ROOT / "artifacts" / "bench" / "tuned_planner"
    work.mkdir(parents=True, exist_ok=True)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, TAPA_BUS_CONNECT=endpoint, TAPA_ROUTER_LISTEN=endpoint, PATH=f"{BIN}:{os.environ['PATH']}")
    base = [start("router", [str(BIN / "tapa-router")], env, work)]
    time.sleep(1.0)
    base.append(start("sim", [str(BIN / "tapa-sim"), "serve"], env, work))
    if args.explore:
        base.append(start("explorer", [str(BIN / "tapa-explorer"), "serve"], env, work))
        base.append(start("detector", [str(BIN / "tapa-detector"), "serve", "--id", "det1"], env, work))
    print(f"{'configuration':<58} {'  '.join(r[:6] for r in ROOMS)}", flush=True)
    grammars = [g == "on" for g in args.grammar.split(",")]
    lists = ["truth", *(["explore:blockwise"] if args.explore else [])]
    configs = [(objects, grammar) for objects in lists for grammar in grammars]
    results: dict[str, dict] = {}
    try:
        for model in args.models.split(","):
            for verify in args.verify.split(","):
                planner_env = {
                    **env,
                    **MODELS[model],
                    **({"TAPA_PLANNER_VERIFY_RESAMPLES": "0"} if verify == "off" else {}),
                }
                planner = start(f"planner-{model}", [str(BIN / "tapa-planner"), "serve"], planner_env, work)
                try:
                    wait_alive(endpoint, ["sim", "planner", *(["explorer", "detector"] if args.explore else [])])
                    for split in args.splits.split(","):
                        for objects, grammar in configs:
                            on = "on" if grammar else "off"
                            label = f"{model} | verify {verify} | {split} | {objects} | grammar {on}"
                            started = time.perf_counter()
                            out_dir = work / label.replace(" | ", "_").replace(" ", "")
                            summary = run_eval(env, SPLITS[split], objects, grammar, out_dir, args.limit)
                            results[label] = {"summary": summary, "seconds": round(time.perf_counter() - started, 1)}
                            print(row(label, summary["summary"]), flush=True)
                finally:
                    stop(planner)
    finally:
        for proc in reversed(base):
            stop(proc)
    out = args.out
    previous = json.loads(out.read_text()) if out.exists() else {}  # runs of other models stay
    out.write_text(json.dumps({**previous, **results}, indent=2))
    print(f"-> {out}")


if __name__ == "__main__":
    main()
