"""Simulator benchmark: frames/s in-process and over Zenoh, bus overhead, scene load times.

    .venv/bin/python benchmarks/sim_bench.py [--frames N] [--scene FloorPlan21]

In-process: the service's own frame handler called directly (render + image messages, no
transport). Over the bus: the same requests to a real ``tapa-sim serve`` process through a
Zenoh router in this process (loopback, shared memory on), interleaved frame by frame with
the in-process calls so that both see the same load. Raw encoding; RGB, and RGB + mask.
Medians of per-frame latency; frames/s = 1 / median. Writes benchmarks/results/sim.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tapa_shared import bus, keys
from tapa_shared.config import BusConfig, RouterConfig
from tapa_shared.schemas import FrameReply, FrameRequest, Pose, ScenesReply, ScenesRequest
from tapa_sim.config import SimConfig
from tapa_sim.frames import View
from tapa_sim.metadata import load_scenes
from tapa_sim.service import SimHandlers
from tapa_sim.simulator import BuiltinBackend

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "sim.json"
SIZES = [(320, 240), (640, 480)]
CHANNELS = {"rgb": ["rgb"], "rgb+mask": ["rgb", "mask"]}


def poses(backend: BuiltinBackend, scene: str, n: int) -> list[Pose]:
    """A deterministic tour: reachable points at grid 0.75, turning 60 degrees per frame."""
    points = backend.reachable(scene, 0.75)[0]
    return [Pose(x=points[i % len(points)][0], z=points[i % len(points)][1], rotation=60.0 * i, horizon=30.0)
            for i in range(n)]  # fmt: skip


def timed(call, items) -> list[float]:
    out = []
    for item in items:
        t = time.perf_counter()
        call(item)
        out.append(time.perf_counter() - t)
    return out


def scene_loads() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        load_scenes(cache)  # parses the 43 MB JSON and writes the compact cache
        first = time.perf_counter() - t
        cached = statistics.median(timed(lambda _: load_scenes(cache), range(5)))
    backend = BuiltinBackend(SimConfig(lru_size=1))
    scene_ms = []
    for name in ("FloorPlan1", "FloorPlan21", "FloorPlan201", "FloorPlan301", "FloorPlan401"):
        t = time.perf_counter()
        backend.reachable(name, 0.25)  # navigation raster + lattice
        s = backend.scene(name)
        x, z = s.nav.start
        backend.frame(name, Pose(x=x, z=z), View(32, 24, 90.0))  # renderer creation + a tiny frame
        scene_ms.append(time.perf_counter() - t)
    backend.close()
    return {
        "catalog_first_s": round(first, 3),
        "catalog_cached_s": round(cached, 4),
        "scene_first_use_median_s": round(statistics.median(scene_ms), 4),
    }


def _zenoh_get_ms(shm: bool, size: int) -> float:
    import zenoh

    endpoint = f"tcp/127.0.0.1:{_free_port()}"

    def conf(mode: str, key: str) -> zenoh.Config:
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("transport/shared_memory/enabled", json.dumps(shm))
        c.insert_json5(key, json.dumps([endpoint]))
        return c

    router = zenoh.open(conf("router", "listen/endpoints"))
    server = zenoh.open(conf("client", "connect/endpoints"))
    client = zenoh.open(conf("client", "connect/endpoints"))
    data = bytes(size)
    q = server.declare_queryable("bench/shm", lambda query: query.reply("bench/shm", data))
    time.sleep(0.3)
    try:
        times = timed(lambda _: [r.ok.payload.to_bytes() for r in client.get("bench/shm", timeout=5)], range(40))
        return round(1000 * statistics.median(times[5:]), 2)
    finally:
        q.undeclare()
        for sess in (client, server, router):
            sess.close()


def shm_check(size: int = 640 * 480 * 7) -> dict[str, float]:
    """Median get/reply time of a raw-frame-sized payload through a router, shared memory on vs off."""
    return {"payload_bytes": size, "shm_on_ms": _zenoh_get_ms(True, size), "shm_off_ms": _zenoh_get_ms(False, size)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60, help="frames per measurement (default 60)")
    ap.add_argument("--scene", default="FloorPlan21")
    args = ap.parse_args()

    print("scene loading ...", file=sys.stderr)
    loads = scene_loads()
    shm = shm_check()

    cfg = SimConfig(max_pixels=1920 * 1080, lru_size=2)
    backend = BuiltinBackend(cfg)
    handlers = SimHandlers(backend, cfg)
    tour = poses(backend, args.scene, args.frames)
    key = keys.SIM_FRAME.key(scene=args.scene)

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = bus.open_router(RouterConfig(listen=[endpoint]))
    env = dict(os.environ, TAPA_BUS_CONNECT=endpoint, TAPA_SIM_WORKERS="1")
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / "tapa-sim"), "serve", "--id", "bench"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    session = bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=30.0), "sim-bench")
    rows = []
    try:
        deadline = time.monotonic() + 60
        while True:  # wait until the service answers
            try:
                bus.request(session, keys.SIM_SCENES.key(), ScenesRequest(), ScenesReply, timeout=2.0)
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        # Fixed cost of one request through the bus: a frame so small that rendering is nothing.
        tiny = [FrameRequest(pose=p, width=8, height=8) for p in tour]
        tiny_ms = round(1000 * statistics.median(timed(lambda r: bus.request(session, key, r, FrameReply), tiny)), 2)
        for width, height in SIZES:
            for label, include in CHANNELS.items():
                reqs = [FrameRequest(pose=p, width=width, height=height, include=include) for p in tour]
                warm = reqs[:5]
                timed(lambda r: handlers.frame(r, scene=args.scene), warm)
                timed(lambda r: bus.request(session, key, r, FrameReply), warm)
                # Interleaved, so that both paths see the same load from the shared machine.
                local, remote = [], []
                for r in reqs:
                    local += timed(lambda r: handlers.frame(r, scene=args.scene), [r])
                    remote += timed(lambda r: bus.request(session, key, r, FrameReply), [r])
                fps_local = 1.0 / statistics.median(local)
                fps_bus = 1.0 / statistics.median(remote)
                rows.append(
                    {
                        "size": f"{width}x{height}",
                        "channels": label,
                        "encoding": "raw",
                        "fps_in_process": round(fps_local, 1),
                        "fps_bus": round(fps_bus, 1),
                        "bus_over_in_process": round(fps_bus / fps_local, 3),
                        "bus_overhead_pct": round(100 * (1 - fps_bus / fps_local), 1),
                        "median_ms_in_process": round(1000 * statistics.median(local), 2),
                        "median_ms_bus": round(1000 * statistics.median(remote), 2),
                    }
                )
                print(f"{width}x{height} {label}: done", file=sys.stderr)
    finally:
        session.close()
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=15)
        router.close()
        backend.close()

    result = {
        "scene": args.scene,
        "frames": args.frames,
        "cpus": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
        "loads": loads,
        "zenoh_shared_memory": shm,
        "bus_request_8x8_ms": tiny_ms,
        "frames_per_s": rows,
        "note": "medians of per-frame latency; the machine is shared, so numbers are noisy",
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")

    print(f"\nscene {args.scene}, {args.frames} frames per row, {os.cpu_count()} CPUs")
    print(f"catalog load: first {loads['catalog_first_s']} s (JSON), cached {loads['catalog_cached_s']} s;"
          f" scene first use {loads['scene_first_use_median_s']} s")  # fmt: skip
    print(f"zenoh get of {shm['payload_bytes']} bytes via router: shared memory on {shm['shm_on_ms']} ms, "
          f"off {shm['shm_off_ms']} ms")  # fmt: skip
    print(f"bus round trip of an 8x8 frame (fixed cost per request): {tiny_ms} ms")
    head = f"{'size':<9} {'channels':<9} {'fps in-proc':>11} {'fps bus':>8} {'bus/in':>7} {'overhead':>9}"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['size']:<9} {r['channels']:<9} {r['fps_in_process']:>11} {r['fps_bus']:>8} "
              f"{r['bus_over_in_process']:>7} {r['bus_overhead_pct']:>8}%")  # fmt: skip
    print(f"\nwrote {RESULTS.relative_to(ROOT)}")
    return 0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


if __name__ == "__main__":
    sys.exit(main())
