"""Helpers for tests (importable as ``tapatest``): free ports, real child processes, liveliness waits."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from tapa_shared import bus

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
ARTIFACTS = ROOT / "artifacts"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bus_env(endpoint: str, **extra: str) -> dict[str, str]:
    """Environment for a child process that joins the bus at ``endpoint``."""
    env = dict(os.environ)
    env["TAPA_BUS_CONNECT"] = endpoint
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env.update(extra)
    return env


class Processes:
    """Real child processes, each in its own process group, always cleaned up."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "wb")
        proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def stop(self, name: str, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int | None:
        proc = self.procs[name]
        if proc.poll() is None:
            os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        for name in list(self.procs):
            self.stop(name)


def wait_alive(session, service: str, count: int = 1, timeout: float = 60.0) -> list[str]:
    """Block until ``count`` instances of ``service`` hold liveliness tokens; return their ids."""
    live = bus.LiveSet(session, f"tapa/alive/{service}/*")
    try:
        if not live.wait_for(lambda keys: len(keys) >= count, timeout):
            raise TimeoutError(f"{service}: {len(live.keys())}/{count} instances alive after {timeout}s")
        return live.instances(service)
    finally:
        live.close()


def wait_until(predicate, timeout: float = 10.0, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return False
