"""The embedded default stack: router + services as local processes, supervised by supervisord.

``up`` writes supervisord's configuration into the run directory, starts it detached (its own
session), then waits until the liveliness token of every process it started is on the bus: the
token ``tapa/alive/<service>/<host>-<pid>`` of that very pid, so tokens left by another stack on
the same port never count. A process that exits is restarted (with backoff when it keeps failing
at start) while the others keep serving; ``status`` shows the restarts. ``down`` stops
supervisord and then every process of the stack that is left, found by the marker in its
environment (``supervision``), so nothing is orphaned when supervisord itself died.

``up`` with ``join`` starts a router that peers with another host's router and runs only the
services named: the processes of this host talk to the local router only.
"""

from __future__ import annotations

import shutil
import socket
import sys
import time
import xmlrpc.client
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tapa_shared import acl, bus, keys
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.logins import Logins

from . import supervision
from .supervision import LIVE_STATES, ProcessState, Program, RunDir, Supervision

# Process type -> entry point (all live in the same environment as this CLI).
SERVICES: dict[str, list[str]] = {
    "router": ["tapa-router"],
    "sim": ["tapa-sim", "serve"],
    "detector": ["tapa-detector", "serve"],
    "explorer": ["tapa-explorer", "serve"],
    "planner": ["tapa-planner", "serve"],
    "gateway": ["tapa-gateway", "serve"],
}

# Services that scale by running more replicas (each serves its own key; callers pick the least loaded).
REPLICATED = ("detector", "planner")


@dataclass(frozen=True)
class Join:
    """Join the stack whose router is at ``endpoint`` (another host's) instead of starting a whole one."""

    endpoint: str
    # A copy of that stack's credentials folder; None only when both run without access control.
    credentials: Credentials | None


@dataclass
class UpResult:
    alive: dict[str, list[str]] = field(default_factory=dict)
    pid: int = 0
    log: str = ""


@dataclass
class Status:
    """What ``tapa status`` shows: every host's services from the bus, and this host's supervised processes."""

    alive: dict[str, list[str]]
    hosts: dict[str, dict[str, list[str]]]
    supervised: list[ProcessState]

    def restarts(self) -> dict[str, int]:
        """Restarts per service of this host's supervised processes."""
        counts: dict[str, int] = {}
        for p in self.supervised:
            counts[p.service] = counts.get(p.service, 0) + p.restarts
        return counts

    def here(self) -> str:
        """This host's name among ``hosts`` ("" when no local stack runs)."""
        return next((host_of(p.instance) for p in self.supervised if p.instance), "")


def _bin(program: str) -> str:
    path = Path(sys.executable).parent / program
    return str(path) if path.exists() else program


def host_name() -> str:
    """This host's name in instance ids: the short hostname, as in the services' default ids."""
    return socket.gethostname().split(".")[0].replace("_", "-")


def host_of(instance: str) -> str:
    """The host part of an instance id ``<host>-<pid>`` (the default form); an id of another form is its own host."""
    head, _, tail = instance.rpartition("-")
    return head if head and tail.isdigit() else instance


def expected(replicas: dict[str, int]) -> dict[str, int]:
    """Instances of every service: ``replicas`` for the replicated ones, one of each other."""
    return {name: replicas.get(name, 1) for name in SERVICES}


def parse_only(text: str) -> dict[str, int]:
    """``detector=4,planner=2,sim`` -> instances per service (the router is always started). ValueError if wrong."""
    counts: dict[str, int] = {"router": 1}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, number = item.partition("=")
        if name not in SERVICES or name == "router":
            raise ValueError(f"unknown service {name!r}: choose from {', '.join(s for s in SERVICES if s != 'router')}")
        number = number or "1"
        if not number.isdigit() or not 1 <= int(number) <= 32:
            raise ValueError(f"{item!r}: the count must be a number from 1 to 32")
        if int(number) > 1 and name not in REPLICATED:
            raise ValueError(f"only {', '.join(REPLICATED)} run as replicas, not {name}")
        counts[name] = int(number)
    if len(counts) == 1:
        raise ValueError("name at least one service, e.g. detector=2")
    return counts


def _programs(want: dict[str, int], creds: Credentials | None, join: Join | None) -> list[Program]:
    programs = []
    for name, count in want.items():
        args = [_bin(SERVICES[name][0]), *SERVICES[name][1:]]
        env: dict[str, str] = {}
        if name == "router":
            if join is not None:
                args += ["--connect", join.endpoint]
            if creds is not None:
                args += ["--acl", str(creds.acl_file), "--credentials", str(creds.router_file)]
                args += ["--zid", creds.router_id()]
            if creds is not None and join is not None:  # the login it presents to the router it joins
                env = {"TAPA_ROUTER_USER": "router", "TAPA_ROUTER_PASSWORD": creds.password("router") or ""}
        elif creds is not None:
            env = {"TAPA_BUS_USER": name, "TAPA_BUS_PASSWORD": creds.password(name) or ""}
        programs.append(
            Program(name, args, count, numbered=name in REPLICATED, env=env, priority=10 if name == "router" else 100)
        )
    return programs


def _log_tail(path: str, lines: int = 20) -> str:
    try:
        return "\n".join(Path(path).read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _not_up(run: RunDir, missing: list[str], why: str, log: str = "") -> TapaError:
    names = f": missing {', '.join(missing)}" if missing else ""
    log = log or str(run.log)
    return TapaError(
        ErrorCode.UNAVAILABLE,
        f"stack did not come up, {why}{names}. Log: {log}\n--- last lines ---\n{_log_tail(log)}",
        {"missing": missing, "log": log},
    )


def _check_join(join: Join, bus_cfg: BusConfig) -> None:
    """Fail at once, before anything starts, when the router to join is not there or refuses these credentials."""
    probe = BusConfig(connect=[join.endpoint], connect_timeout_s=min(bus_cfg.connect_timeout_s, 10.0))
    if join.credentials is not None:
        probe.user, probe.password = "tapa", join.credentials.password("tapa") or ""
    try:
        session = bus.open_session(probe, "tapa up --join")
    except TapaError as exc:
        login = " with these credentials (they change at every 'tapa up' there)" if join.credentials else ""
        raise TapaError(
            ErrorCode.UNAVAILABLE, f"cannot join {join.endpoint}: no router there let us in{login}"
        ) from exc
    try:
        routers = [str(z) for z in session.info.routers_zid()]
    finally:
        session.close()
    if join.credentials is not None and join.credentials.router_id() not in routers:
        raise TapaError(
            ErrorCode.INVALID,
            f"cannot join {join.endpoint}: the router there is not the one these credentials belong to "
            "(copy the credentials/ folder of the host whose router you join)",
        )


def up(
    bus_cfg: BusConfig,
    replicas: dict[str, int] | None = None,
    timeout: float = 180.0,
    run_dir: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    secure: bool = True,
    *,
    only: dict[str, int] | None = None,
    join: Join | None = None,
    name: str | None = None,
    supervise: Supervision = Supervision(),
) -> UpResult:
    """Start the stack (``replicas``: {"detector": 2, "planner": 2}) and return once every process is alive.

    ``only``: just these services (and the router), e.g. {"router": 1, "detector": 4}; ``join``: peer
    with another host's router; ``name``: this host's name in instance ids (default the hostname).
    ``secure`` (the default): fresh per-component passwords in the run directory (or, when joining,
    a copy of the joined stack's), and a router that lets each component serve only its own keys
    and call only what it declares (``tapa_shared.acl``); ``tapa`` commands then log in as ``tapa``
    from the same directory.
    """
    unknown = set(replicas or {}) - set(REPLICATED)
    if unknown:
        raise TapaError(ErrorCode.INVALID, f"only {', '.join(REPLICATED)} run as replicas, not {sorted(unknown)}")
    want = only or expected(replicas or {})
    node = keys.check_chunk(name or host_name(), "host name")
    run = RunDir(run_dir or acl.run_dir())
    run.path.mkdir(parents=True, exist_ok=True)
    if (head := supervision.supervisor(run)) is not None:
        raise TapaError(ErrorCode.INVALID, f"a stack is already running (supervisord pid {head.pid}); run 'tapa down'")
    if left := supervision.members(run):
        pids = " ".join(str(p.pid) for p in left)
        raise TapaError(ErrorCode.INVALID, f"processes of an earlier stack still run (pids {pids}); run 'tapa down'")
    if join is not None:
        _check_join(join, bus_cfg)
    folder = run.path / "credentials"
    if not secure:
        creds = None
        shutil.rmtree(folder, ignore_errors=True)  # no stale logins for an open stack
    elif join is not None and join.credentials is not None:
        creds = Credentials.join(folder, join.credentials, bus_cfg.connect)
    else:
        creds = Credentials.create(folder, bus_cfg.connect)
    if creds is not None:
        # The outside clients' logins ('tapa login create') outlive the credentials: let them in again.
        logins = Logins.local(run.path)
        logins.point_at(bus_cfg.connect)
        creds.admit(logins.passwords())
        bus_cfg = creds.bus_for("tapa", bus_cfg)
    try:
        supervision.write_config(run, _programs(want, creds, join), node, supervise)
    except ValueError as exc:
        raise TapaError(ErrorCode.INVALID, str(exc)) from None
    proc = supervision.start(run)
    try:
        # Joining: a router token besides ours shows that the link to the other host is up.
        alive = _wait(run, proc.poll, want, node, bus_cfg, timeout, progress, routers=2 if join else 1)
        return UpResult(alive=alive, pid=proc.pid, log=str(run.logs))
    except BaseException:
        down(run_dir=run.path)
        raise


def _states(run: RunDir, exited: Callable[[], int | None]) -> list[ProcessState]:
    """supervisord's processes now ([] while it is not answering yet); fails when it or one of them gave up."""
    if exited() is not None:
        raise _not_up(run, [], "supervisord exited")
    try:
        states = supervision.processes(run)
    except (OSError, xmlrpc.client.Error):
        return []
    for p in states:
        if p.state == "FATAL":
            raise _not_up(run, [p.name], f"{p.name} exited at every start, so supervisord gave up on it", p.log)
    return states


def _wait(
    run: RunDir,
    exited: Callable[[], int | None],
    want: dict[str, int],
    node: str,
    bus_cfg: BusConfig,
    timeout: float,
    progress: Callable[[int, int], None] | None,
    routers: int,
) -> dict[str, list[str]]:
    """Wait until every supervised process holds its token for its current pid and ``routers`` routers hold theirs.

    Returns the instance ids of the supervised processes.
    """
    deadline = time.monotonic() + timeout
    total = sum(want.values())
    session = live = None
    try:
        while True:
            states = _states(run, exited)
            fresh = {p.name: keys.alive(p.service, f"{node}-{p.pid}") for p in states if p.state in LIVE_STATES}
            if live is None and "router" in fresh:
                try:
                    session = bus.open_session(BusConfig(**{**bus_cfg.__dict__, "connect_timeout_s": 2.0}), "tapa up")
                    live = bus.LiveSet(session)
                except TapaError:
                    pass  # the router is still starting
            alive = live.keys() if live is not None else set()
            done = {name for name, key in fresh.items() if key in alive}
            linked = len(bus.instances_of(alive, "router")) >= routers
            if progress:
                progress(len(done), total)
            if len(done) == total and linked:
                return {s: sorted(f"{node}-{p.pid}" for p in states if p.service == s) for s in want}
            if time.monotonic() > deadline:
                if len(done) == total:
                    raise _not_up(
                        run, [], f"no link to the other routers after {timeout:g} s", str(run.logs / "router.log")
                    )
                missing = sorted({p.name for p in states} - done) or sorted(want)
                raise _not_up(run, missing, f"not alive after {timeout:g} s")
            time.sleep(0.25)
    finally:
        if live is not None:
            live.close()
        if session is not None:
            session.close()


def restart_router(bus_cfg: BusConfig, timeout: float = 60.0, run_dir: Path | None = None) -> float:
    """Restart the local stack's router, which reads its logins and ACL only as it starts; wait until all is back.

    The other processes keep running and reconnect by themselves; a request on its way through the
    router meanwhile fails (``unavailable`` or ``timeout``). Returns the seconds from the stop until
    every supervised process held its token again, with as many routers linked as before.
    """
    run = RunDir(run_dir or acl.run_dir())
    head = supervision.supervisor(run)
    if head is None:
        raise TapaError(ErrorCode.UNAVAILABLE, f"no stack runs from {run.path} ('tapa up' starts one)")
    try:
        routers = len(status(bus_cfg, run_dir=run.path).alive.get("router", []))  # other hosts' too
    except TapaError:  # the router is down already: it will start with the new files all the same
        routers = 1
    try:
        want = Counter(p.service for p in supervision.processes(run))
        started = time.monotonic()
        supervision.restart(run, "router")
    except (OSError, xmlrpc.client.Error) as exc:
        raise TapaError(ErrorCode.UNAVAILABLE, f"supervisord did not restart the router: {exc}") from None

    def exited() -> int | None:
        return None if head.is_running() else 1

    _wait(run, exited, want, run.host.read_text().strip(), bus_cfg, timeout, None, routers=max(routers, 1))
    return time.monotonic() - started


def down(timeout: float = 10.0, run_dir: Path | None = None) -> bool:
    """Stop the stack: supervisord, then any process of it left over (SIGTERM, bounded wait, SIGKILL).

    False if nothing of it ran.
    """
    run = RunDir(run_dir or acl.run_dir())
    found = supervision.stop(run, timeout)
    run.pid.unlink(missing_ok=True)
    shutil.rmtree(run.path / "credentials", ignore_errors=True)  # the next up makes new ones
    return found


def status(bus_cfg: BusConfig, settle: float = 0.5, run_dir: Path | None = None) -> Status:
    """Services alive on the bus right now (every host's, from their liveliness tokens) and this host's supervision."""
    session = bus.open_session(BusConfig(**{**bus_cfg.__dict__, "connect_timeout_s": 2.0}), "tapa status")
    try:
        live = bus.LiveSet(session)
        time.sleep(settle)  # the history of existing tokens arrives asynchronously
        found = live.by_service()
        live.close()
    finally:
        session.close()
    run = RunDir(run_dir or acl.run_dir())
    supervised: list[ProcessState] = []
    if supervision.supervisor(run) is not None:
        try:
            supervised = supervision.processes(run)
        except (OSError, xmlrpc.client.Error):
            supervised = []
    hosts: dict[str, dict[str, list[str]]] = {}
    for service, ids in found.items():
        for instance in ids:
            hosts.setdefault(host_of(instance), {}).setdefault(service, []).append(instance)
    return Status(alive=found, hosts=hosts, supervised=supervised)
