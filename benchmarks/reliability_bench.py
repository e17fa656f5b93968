"""Reliability figures for docs/reliability.md: router restart recovery, and /healthz with 50 clients waiting.

Starts a whole stack as real processes on loopback (the fault suite's ``tapatest.Stack``), then:
- ``/healthz`` latency (p50/p95 of ``--probes`` calls) while 50 HTTP clients wait on plans with the
  planner frozen (SIGSTOP), so every one of them is really waiting;
- ``--restarts`` times: SIGKILL the router, start it again on the same port, and time until a
  ``tapa/plan`` request from an already open Zenoh session succeeds again (sessions reconnect on
  their own; no service restarts).
Prints the figures and writes benchmarks/results/reliability.json. Not a test: nothing is asserted.

    .venv/bin/python benchmarks/reliability_bench.py [--restarts 5] [--probes 200] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from tapa_shared import bus, keys  # noqa: E402
from tapa_shared.config import BusConfig  # noqa: E402
from tapa_shared.errors import TapaError  # noqa: E402
from tapa_shared.schemas import GatewayPlanReply, GatewayPlanRequest, PlanOptions  # noqa: E402
from tapatest import Stack, wait_until  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "reliability.json"
LIVING = ["Television", "RemoteControl", "Sofa", "FloorLamp", "CoffeeTable"]
REQUEST = GatewayPlanRequest(instruction="Turn on the TV", objects=LIVING, options=PlanOptions(max_tokens=48))
WAITING = 50


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def healthz_with_waiting_clients(stack: Stack, probes: int) -> dict[str, float]:
    planner = stack.procs.procs["planner"].pid
    statuses: list[int] = []

    def wait_for_plan(n: int) -> None:
        body = {"instruction": f"client {n}: turn on the lamp", "objects": LIVING, "options": {"max_tokens": 24}}
        with httpx.Client(base_url=stack.url, timeout=600) as c:
            statuses.append(c.post("/v1/plans", json=body).status_code)

    with httpx.Client(base_url=stack.url, timeout=30) as http:
        before = len(http.get("/v1/history", params={"limit": 1000}).json())
        os.killpg(planner, signal.SIGSTOP)
        threads = [threading.Thread(target=wait_for_plan, args=(n,)) for n in range(WAITING)]
        try:
            for t in threads:
                t.start()
            wait_until(lambda: len(http.get("/v1/history", params={"limit": 1000}).json()) >= before + WAITING, 60)
            times = []
            for _ in range(probes):
                t0 = time.perf_counter()
                http.get("/healthz").raise_for_status()
                times.append(time.perf_counter() - t0)
        finally:
            os.killpg(planner, signal.SIGCONT)
    for t in threads:
        t.join(600)
    return {
        "waiting_clients": WAITING,
        "probes": probes,
        "p50_ms": round(statistics.median(times) * 1000, 2),
        "p95_ms": round(_pct(times, 0.95) * 1000, 2),
        "max_ms": round(max(times) * 1000, 2),
        "plans_answered_200": statuses.count(200),
    }


def router_restart(stack: Stack, session, restarts: int) -> dict[str, object]:
    seconds = []
    for _ in range(restarts):
        bus.request(session, keys.GATEWAY_PLAN.key(), REQUEST, GatewayPlanReply, timeout=120)
        stack.procs.stop("router", signal.SIGKILL)
        stack.start("router")
        t0 = time.monotonic()
        while True:
            try:
                bus.request(session, keys.GATEWAY_PLAN.key(), REQUEST, GatewayPlanReply, timeout=10)
                break
            except TapaError:
                time.sleep(0.1)
        seconds.append(round(time.monotonic() - t0, 2))
    return {"restarts": restarts, "seconds": seconds, "median_s": statistics.median(seconds), "max_s": max(seconds)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--restarts", type=int, default=5, help="router restarts to time")
    parser.add_argument("--probes", type=int, default=200, help="/healthz calls with the clients waiting")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as run_dir:
        stack = Stack(Path(run_dir), extra_env={"TAPA_DETECTOR_EMBEDDING": "false"})
        connect = BusConfig(connect=[stack.endpoint], connect_timeout_s=30)
        stack.start_all(lambda: bus.open_session(connect, "bench"))
        session = bus.open_session(connect, "bench")
        try:
            results = {
                "machine": f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at start",
                "healthz": healthz_with_waiting_clients(stack, args.probes),
                "router_restart": router_restart(stack, session, args.restarts),
            }
        finally:
            session.close()
            stack.stop()
    print(json.dumps(results, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
