"""The embedded default stack: router + every service as local processes under honcho.

``up`` writes a Procfile into the run directory, starts ``honcho start`` detached (its own
session, output to ``stack.log``), then watches liveliness tokens until every expected
service is alive. ``down`` sends SIGTERM, waits a bounded time, then kills leftovers —
honcho waits forever on a child that ignores SIGTERM, so we never rely on it alone.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import psutil

from tapa_shared import acl, bus, keys
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig
from tapa_shared.errors import ErrorCode, TapaError

# Process type -> entry point (all live in the same environment as this CLI).
SERVICES: dict[str, str] = {
    "router": "tapa-router",
    "sim": "tapa-sim serve",
    "detector": "tapa-detector serve",
    "explorer": "tapa-explorer serve",
    "planner": "tapa-planner serve",
    "gateway": "tapa-gateway serve",
}


@dataclass
class StackPaths:
    run_dir: Path

    @property
    def procfile(self) -> Path:
        return self.run_dir / "Procfile"

    @property
    def log(self) -> Path:
        return self.run_dir / "stack.log"

    @property
    def pid(self) -> Path:
        return self.run_dir / "stack.pid"


@dataclass
class UpResult:
    alive: dict[str, list[str]] = field(default_factory=dict)
    pid: int = 0
    log: str = ""


def _bin(entry: str) -> str:
    program, *args = entry.split()
    path = Path(sys.executable).parent / program
    return " ".join([str(path) if path.exists() else program, *args])


def write_procfile(paths: StackPaths, creds: Credentials | None) -> None:
    """One line per process; with ``creds``, the router enforces the ACL and each service logs in as itself."""
    lines = []
    for name, entry in SERVICES.items():
        command = _bin(entry)
        if creds is not None and name == "router":
            command += f" --acl {creds.acl_file} --credentials {creds.router_file}"
        elif creds is not None:
            command = f"env TAPA_BUS_USER={name} TAPA_BUS_PASSWORD={creds.password(name)} {command}"
        lines.append(f"{name}: exec {command}")
    fd = os.open(paths.procfile, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)  # it holds the passwords
    with os.fdopen(fd, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def running_pid(paths: StackPaths) -> int | None:
    try:
        pid = int(paths.pid.read_text().strip())
    except (FileNotFoundError, ValueError):
        return None
    return pid if psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE else None


# Services that scale by running more replicas (each serves its own key; callers pick the least loaded).
REPLICATED = ("detector", "planner")


def expected(replicas: dict[str, int]) -> dict[str, int]:
    """Instances of every service: ``replicas`` for the replicated ones, one of each other."""
    return {name: replicas.get(name, 1) for name in SERVICES}


def first_exit(log_path: Path) -> str | None:
    """The process honcho saw stop first (``planner.1 stopped (rc=1)``): the likely culprit."""
    try:
        text = log_path.read_text(errors="replace")
    except FileNotFoundError:
        return None
    match = re.search(r"system\s+\|\s+(\S+) stopped \(rc=(-?\d+)\)", text)
    return f"{match.group(1)} exited with code {match.group(2)}" if match else None


def _exited(paths: StackPaths) -> str:
    return f"{first_exit(paths.log) or 'a process exited'}, so honcho stopped the rest"


def _not_up(paths: StackPaths, missing: list[str], why: str) -> TapaError:
    names = f": missing {', '.join(missing)}" if missing else ""
    return TapaError(
        ErrorCode.UNAVAILABLE,
        f"stack did not come up, {why}{names}. Log: {paths.log} (lines prefixed with the service name)"
        f"\n--- last lines ---\n{_tail(paths.log)}",
        {"missing": missing, "log": str(paths.log)},
    )


def _tail(path: Path, lines: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except FileNotFoundError:
        return ""


def up(
    bus_cfg: BusConfig,
    replicas: dict[str, int] | None = None,
    timeout: float = 180.0,
    run_dir: Path | None = None,
    progress=None,
    secure: bool = True,
) -> UpResult:
    """Start the stack (``replicas``: {"detector": 2, "planner": 2}) and return once every token is up.

    ``secure`` (the default): fresh per-component passwords in the run directory, and a router
    that lets each component serve only its own keys and call only what it declares
    (``tapa_shared.acl``); ``tapa`` commands then log in as ``tapa`` from the same directory.
    """
    unknown = set(replicas or {}) - set(REPLICATED)
    if unknown:
        raise TapaError(ErrorCode.INVALID, f"only {', '.join(REPLICATED)} run as replicas, not {sorted(unknown)}")
    want = expected(replicas or {})
    paths = StackPaths(run_dir or acl.run_dir())
    paths.run_dir.mkdir(parents=True, exist_ok=True)
    if (pid := running_pid(paths)) is not None:
        raise TapaError(ErrorCode.INVALID, f"a stack is already running (honcho pid {pid}); run 'tapa down' first")
    folder = paths.run_dir / "credentials"
    creds = Credentials.create(folder, bus_cfg.connect) if secure else None
    if creds is None:
        shutil.rmtree(folder, ignore_errors=True)  # no stale logins for an open stack
    else:
        bus_cfg = creds.bus_for("tapa", bus_cfg)
    write_procfile(paths, creds)
    log = open(paths.log, "wb")
    proc = subprocess.Popen(
        [
            _bin("honcho"),
            "--no-colour",
            "-f",
            str(paths.procfile),
            "-d",
            os.getcwd(),
            "start",
            "-c",
            ",".join(f"{name}={want[name]}" for name in REPLICATED),
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    paths.pid.write_text(str(proc.pid))
    deadline = time.monotonic() + timeout
    session = None
    try:
        while session is None:
            try:
                session = bus.open_session(BusConfig(**{**bus_cfg.__dict__, "connect_timeout_s": 2.0}), "tapa up")
            except TapaError:
                if proc.poll() is not None:  # it failed before the router was even reachable
                    raise _not_up(paths, [], _exited(paths)) from None
                if time.monotonic() > deadline:
                    raise
        live = bus.LiveSet(session)
        counts: Counter[str] = Counter()

        def ready(alive: set[str]) -> bool:
            counts.clear()
            counts.update(parts[0] for parts in map(keys.alive_parts, alive) if parts is not None)
            if progress:
                progress(sum(min(counts[s], n) for s, n in want.items()), sum(want.values()))
            return all(counts[s] >= n for s, n in want.items())

        while not live.wait_for(ready, 0.5):
            if proc.poll() is not None or time.monotonic() > deadline:
                missing = [f"{s} ({counts[s]}/{n})" for s, n in want.items() if counts[s] < n]
                if proc.poll() is not None:
                    why = _exited(paths)
                else:
                    why = f"not alive after {timeout:g} s"
                raise _not_up(paths, missing, why)
        alive = live.by_service()
        live.close()
        return UpResult(alive={s: alive.get(s, []) for s in want}, pid=proc.pid, log=str(paths.log))
    except BaseException:
        down(run_dir=paths.run_dir)
        raise
    finally:
        if session is not None:
            session.close()


def down(timeout: float = 10.0, run_dir: Path | None = None) -> bool:
    """Stop the stack: SIGTERM, bounded wait, then SIGKILL of whatever is left. False if none ran."""
    paths = StackPaths(run_dir or acl.run_dir())
    pid = running_pid(paths)
    if pid is None:
        paths.pid.unlink(missing_ok=True)
        return False
    root = psutil.Process(pid)
    family = [root, *root.children(recursive=True)]
    for p in family:
        try:
            p.send_signal(signal.SIGTERM)
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(family, timeout=timeout)
    for p in alive:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(alive, timeout=5)
    paths.pid.unlink(missing_ok=True)
    shutil.rmtree(paths.run_dir / "credentials", ignore_errors=True)  # the next up makes new ones
    return True


def status(bus_cfg: BusConfig, settle: float = 0.5) -> dict[str, list[str]]:
    """Services alive on the bus right now, from their liveliness tokens."""
    session = bus.open_session(BusConfig(**{**bus_cfg.__dict__, "connect_timeout_s": 2.0}), "tapa status")
    try:
        live = bus.LiveSet(session)
        time.sleep(settle)  # the history of existing tokens arrives asynchronously
        found = live.by_service()
        live.close()
        return found
    finally:
        session.close()
