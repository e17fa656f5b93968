"""Gateway benchmark: end-to-end latency of tapa/plan and throughput with concurrent clients.

Starts its own stack (``tapa up`` machinery on free loopback ports), then measures:
- p50/p95 latency with a cached scene (object list reused) and a fresh scene (block-wise
  exploration each time), split into explore / plan / gateway overhead;
- the gateway's own overhead: end-to-end time minus the planner's own total time;
- requests/s with 1, 2, 4 and 8 concurrent clients (object-list requests).
Prints a table and writes benchmarks/results/gateway.json. Not a test: nothing is asserted.

    .venv/bin/python benchmarks/gateway_bench.py [--repeats 10] [--planners N] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from tapa_gateway import stack
from tapa_shared import bus, keys
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig
from tapa_shared.schemas import GatewayPlanReply, GatewayPlanRequest, PlanOptions

RESULTS = Path(__file__).parent / "results" / "gateway.json"
LIVING = ["Television", "RemoteControl", "Sofa", "FloorLamp", "CoffeeTable", "ArmChair"]
FRESH_SCENES = ["FloorPlan221", "FloorPlan222", "FloorPlan223", "FloorPlan224", "FloorPlan225"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def _summary(values: list[float]) -> dict[str, float]:
    return {"p50": statistics.median(values), "p95": _pct(values, 0.95), "n": len(values)}


def _plan(session, request: GatewayPlanRequest) -> tuple[float, GatewayPlanReply]:
    t0 = time.perf_counter()
    reply = bus.request(session, keys.GATEWAY_PLAN.key(), request, GatewayPlanReply, timeout=900)
    return time.perf_counter() - t0, reply


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=10, help="requests per latency series")
    parser.add_argument("--max-tokens", type=int, default=160, help="plan length budget per request")
    parser.add_argument("--planners", type=int, default=1, help="planner replicas in the stack")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()

    endpoint = f"tcp/127.0.0.1:{_port()}"
    run_dir = Path(tempfile.mkdtemp(prefix="tapa-bench-"))
    os.environ.update(
        TAPA_ROUTER_LISTEN=endpoint,
        TAPA_BUS_CONNECT=endpoint,
        TAPA_RUN_DIR=str(run_dir),
        TAPA_GATEWAY_HTTP_PORT=str(_port()),
        TAPA_GATEWAY_DB_PATH=str(run_dir / "gw.sqlite3"),
    )
    cfg = BusConfig(connect=[endpoint])
    print(f"starting the stack in {run_dir} ...", file=sys.stderr)
    stack.up(cfg, {"detector": 2, "planner": args.planners}, run_dir=run_dir)
    cfg = Credentials(run_dir / "credentials").bus_for("tapa", cfg)  # the stack runs with access control
    session = bus.open_session(cfg, "bench")
    options = PlanOptions(max_tokens=args.max_tokens)
    results: dict = {
        "machine": {"cpus": os.cpu_count(), "loadavg_before": os.getloadavg()},
        "repeats": args.repeats,
        "planners": args.planners,
    }
    try:
        # Warm-up: load the model's prompt cache and the scene caches.
        _plan(session, GatewayPlanRequest(instruction="warm up", objects=LIVING, options=options))
        _plan(session, GatewayPlanRequest(instruction="warm up", scene="FloorPlan201", options=options))

        series: dict[str, dict[str, list[float]]] = {}
        for label, make in (
            (
                "cached scene",
                lambda i: GatewayPlanRequest(
                    instruction=f"I want to watch TV ({i})", scene="FloorPlan201", options=options
                ),
            ),
            (
                "fresh scene (block-wise)",
                lambda i: GatewayPlanRequest(
                    instruction="I want to watch TV",
                    scene=FRESH_SCENES[i % len(FRESH_SCENES)],
                    refresh=True,
                    options=options,
                ),
            ),
        ):
            rows: dict[str, list[float]] = {"total": [], "explore": [], "plan": [], "overhead": []}
            for i in range(args.repeats):
                total, reply = _plan(session, make(i))
                planner_total = reply.plan.timings.get("total_s", reply.timings.get("plan_s", 0.0))
                explore = reply.timings.get("explore_s", 0.0)
                rows["total"].append(total)
                rows["explore"].append(explore)
                rows["plan"].append(planner_total)
                rows["overhead"].append(total - explore - planner_total)
                print(f"{label} {i + 1}/{args.repeats}: {total:.2f} s", file=sys.stderr)
            series[label] = rows
        results["latency"] = {label: {k: _summary(v) for k, v in rows.items()} for label, rows in series.items()}

        throughput = {}
        for clients in (1, 2, 4, 8):
            done: list[float] = []
            per_client = max(2, args.repeats // 2)

            def worker(n: int, count: int = per_client, done: list[float] = done) -> None:
                s = bus.open_session(cfg, f"bench-{n}")
                for i in range(count):
                    _plan(
                        s,
                        GatewayPlanRequest(
                            instruction=f"client {n} turn on the lamp {i}",
                            objects=LIVING,
                            options=PlanOptions(max_tokens=64),
                        ),
                    )
                    done.append(time.perf_counter())
                s.close()

            t0 = time.perf_counter()
            threads = [threading.Thread(target=worker, args=(n,)) for n in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            throughput[clients] = len(done) / (time.perf_counter() - t0)
            print(f"{clients} clients: {throughput[clients]:.2f} req/s", file=sys.stderr)
        results["requests_per_s"] = throughput
        results["machine"]["loadavg_after"] = os.getloadavg()
    finally:
        session.close()
        stack.down(run_dir=run_dir)

    print("\n| series | total p50 | total p95 | explore p50 | plan p50 | gateway overhead p50 |")
    print("|---|---|---|---|---|---|")
    for label, row in results["latency"].items():
        print(
            f"| {label} | {row['total']['p50']:.2f} s | {row['total']['p95']:.2f} s | {row['explore']['p50']:.2f} s"
            f" | {row['plan']['p50']:.2f} s | {row['overhead']['p50'] * 1000:.0f} ms |"
        )
    print("\n| concurrent clients | " + " | ".join(str(c) for c in throughput) + " |")
    print("|---|" + "---|" * len(throughput))
    print("| requests/s | " + " | ".join(f"{v:.2f}" for v in throughput.values()) + " |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"\nwritten to {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
