"""The local stack's processes under supervisord (the ``supervisor`` package).

supervisord restarts a process that exits (a crashed detector comes back while the others keep
serving) and backs off when one keeps failing at start (1 s, 2 s, 3 s, ... then it gives up:
``FATAL``). This module writes its configuration into the run directory, starts it, reads the
state of its processes over its XML-RPC socket (owner-only Unix socket), counts restarts with an
event listener, and finds the stack's processes again without trusting a pid file: every one of
them carries ``TAPA_STACK_RUN_DIR`` in its environment, so they are found even when supervisord
itself died and left them behind.

By hand: ``supervisorctl -c <run dir>/supervisord.conf status``.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import xmlrpc.client
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import psutil
from supervisor import childutils
from supervisor.xmlrpc import Faults, SupervisorTransport

MARKER = "TAPA_STACK_RUN_DIR"
LISTENER = "restarts"
# States in which a process is, or is about to be, serving.
LIVE_STATES = ("STARTING", "RUNNING")
# Where a start comes from when supervisord restarts a process on its own (not a first or manual start).
_RESTARTED_FROM = ("EXITED", "BACKOFF")
# sockaddr_un holds 108 bytes with the terminating NUL.
_MAX_SOCKET_PATH = 107


@dataclass(frozen=True)
class Supervision:
    """How supervisord treats every process of the stack."""

    # A process that exits sooner has not started: it is tried again after 1 s, 2 s, ... (supervisord's backoff).
    # Generous, because a service that fails at start-up (a missing model file) spends seconds importing first,
    # more on a busy machine; one that outlives this before it exits counts as started, and supervisord would
    # restart it for ever instead of giving up on it.
    start_s: int = 10
    # Failed starts in a row before supervisord gives up on a process (state FATAL).
    retries: int = 3
    # SIGTERM, then SIGKILL of the process group after this long.
    stop_timeout_s: int = 10


@dataclass(frozen=True)
class Program:
    """One kind of process: ``count`` copies of ``args``, each given ``--id <node>-<its pid>``."""

    name: str
    args: list[str]
    count: int = 1
    numbered: bool = False  # replicas are named <name>_1, <name>_2, ...
    env: dict[str, str] = field(default_factory=dict)
    priority: int = 100  # lower starts first and stops last


@dataclass
class RunDir:
    """The files of one stack in its run directory."""

    path: Path

    @property
    def conf(self) -> Path:
        return self.path / "supervisord.conf"

    @property
    def socket(self) -> Path:
        return self.path / "supervisor.sock"

    @property
    def log(self) -> Path:
        return self.path / "supervisord.log"

    @property
    def pid(self) -> Path:
        return self.path / "stack.pid"

    @property
    def logs(self) -> Path:
        return self.path / "logs"

    @property
    def restarts(self) -> Path:
        return self.path / "restarts.json"

    @property
    def host(self) -> Path:
        return self.path / "host"


@dataclass
class ProcessState:
    """One supervised process as supervisord sees it."""

    name: str  # detector_1, sim, ...
    service: str
    state: str  # STARTING, RUNNING, BACKOFF, EXITED, FATAL, STOPPED, ...
    pid: int
    restarts: int
    exit_status: int
    log: str
    description: str
    instance: str = ""  # its id on the bus while it runs (<host>-<pid>)


def _value(text: str) -> str:
    """A supervisord config value: it expands ``%(name)s``, so a literal percent sign is doubled."""
    return text.replace("%", "%%")


def _env(env: dict[str, str]) -> str:
    for key, value in env.items():
        if '"' in value or "\n" in value:
            raise ValueError(f"{key} cannot be passed to supervisord: it contains a quote or a newline")
    return ",".join(f'{key}="{_value(value)}"' for key, value in env.items())


def write_config(run: RunDir, programs: list[Program], node: str, cfg: Supervision) -> None:
    """supervisord's configuration (mode 600: the environment of the programs holds their passwords)."""
    if len(str(run.socket)) > _MAX_SOCKET_PATH:
        raise ValueError(f"the run directory {run.path} is too long a path for supervisord's Unix socket")
    run.logs.mkdir(parents=True, exist_ok=True)
    lines = [
        "[unix_http_server]",
        f"file={_value(str(run.socket))}",
        "chmod=0700",
        "[supervisord]",
        "nodaemon=true",
        "silent=true",
        f"logfile={_value(str(run.log))}",
        f"pidfile={_value(str(run.pid))}",
        f"childlogdir={_value(str(run.logs))}",
        "[rpcinterface:supervisor]",
        "supervisor.rpcinterface_factory=supervisor.rpcinterface:make_main_rpcinterface",
        "[supervisorctl]",
        f"serverurl=unix://{_value(str(run.socket))}",
        f"[eventlistener:{LISTENER}]",
        f"command={_value(shlex.join([sys.executable, '-m', __name__, str(run.restarts)]))}",
        "events=PROCESS_STATE_STARTING",
        "stdout_logfile=NONE",  # its stdout is the event protocol, nothing to keep
        f"stderr_logfile={_value(str(run.logs / f'{LISTENER}.log'))}",
    ]
    for p in programs:
        # sh's $$ is the pid the service keeps after exec: its id <node>-<pid> is the default id form,
        # with this host's name, and tells a fresh token from a leftover one.
        command = f"exec {shlex.join(p.args)} --id {shlex.quote(node)}-$$"
        process = f"{p.name}_%(process_num)d" if p.numbered else p.name
        lines += [
            f"[program:{p.name}]",
            f"command={_value(shlex.join(['/bin/sh', '-c', command]))}",
            f"process_name={process}",
            f"numprocs={p.count}",
            "numprocs_start=1",
            f"priority={p.priority}",
            f"directory={_value(os.getcwd())}",
            "autorestart=true",
            f"startsecs={cfg.start_s}",
            f"startretries={cfg.retries}",
            f"stopwaitsecs={cfg.stop_timeout_s}",
            "stopasgroup=true",
            "killasgroup=true",
            "redirect_stderr=true",
            f"stdout_logfile={_value(str(run.logs))}/{process}.log",
            "stdout_logfile_maxbytes=10MB",
            "stdout_logfile_backups=1",
        ]
        if p.env:
            lines.append(f"environment={_env(p.env)}")
    fd = os.open(run.conf, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    run.host.write_text(node)
    run.restarts.unlink(missing_ok=True)


def start(run: RunDir) -> subprocess.Popen:
    """Start supervisord in its own session; it and every process it starts carry the run directory's marker."""
    supervisord = Path(sys.executable).parent / "supervisord"
    with open(run.log, "ab") as out:  # what it says before its own log is open (a bad config)
        return subprocess.Popen(
            [str(supervisord), "-n", "-c", str(run.conf)],
            env={**os.environ, MARKER: str(run.path)},
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )


def _is_supervisord(proc: psutil.Process, run: RunDir) -> bool:
    """Whether ``proc`` is this run directory's supervisord: a pid file alone may name any process by now."""
    try:
        cmdline = proc.cmdline()
        return (
            proc.status() != psutil.STATUS_ZOMBIE
            and any(Path(arg).name == "supervisord" for arg in cmdline[:2])
            and str(run.conf) in cmdline
        )
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return False


def members(run: RunDir) -> list[psutil.Process]:
    """Every live process of this run directory's stack (supervisord included), found by its marker."""
    found = []
    for proc in psutil.process_iter(["environ", "status"]):
        environ = proc.info["environ"] or {}
        if environ.get(MARKER) == str(run.path) and proc.info["status"] != psutil.STATUS_ZOMBIE:
            found.append(proc)
    return found


def supervisor(run: RunDir) -> psutil.Process | None:
    """This stack's supervisord, if it runs: the pid file's process if it is ours, else one found by its marker."""
    try:
        proc = psutil.Process(int(run.pid.read_text().strip()))
        if _is_supervisord(proc, run):
            return proc
    except (FileNotFoundError, ValueError, psutil.NoSuchProcess):
        pass
    return next((p for p in members(run) if _is_supervisord(p, run)), None)


def _terminate(procs: list[psutil.Process], timeout: float) -> None:
    for p in procs:
        try:
            p.terminate()
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(procs, timeout=timeout)
    for p in alive:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(alive, timeout=5)


def stop(run: RunDir, timeout: float) -> bool:
    """Stop supervisord (it stops its processes), then whatever of the stack is left. False if nothing ran."""
    head = supervisor(run)
    if head is not None:
        _terminate([head], timeout)
    left = members(run)
    _terminate(left, timeout)
    return head is not None or bool(left)


def rpc(run: RunDir) -> xmlrpc.client.ServerProxy:
    """supervisord's XML-RPC interface over its Unix socket."""
    return xmlrpc.client.ServerProxy(
        "http://localhost", transport=SupervisorTransport(None, None, f"unix://{run.socket}")
    )


def restart(run: RunDir, name: str) -> None:
    """Stop process ``name`` (if it runs) and start it again; this is not one of the restarts counted.

    Raises OSError or xmlrpc.client.Fault when supervisord does not answer or refuses.
    """
    server = rpc(run).supervisor
    try:
        server.stopProcess(name, True)
    except xmlrpc.client.Fault as exc:
        if exc.faultCode != Faults.NOT_RUNNING:
            raise
    server.startProcess(name, False)  # its liveliness token, not supervisord's start time, tells when it serves


def processes(run: RunDir) -> list[ProcessState]:
    """The supervised services (not the restart counter), with their restarts and ids so far.

    Raises OSError or xmlrpc.client.Fault when supervisord does not answer.
    """
    try:
        restarts = json.loads(run.restarts.read_text())
    except (FileNotFoundError, ValueError):
        restarts = {}
    host = run.host.read_text().strip()
    return [
        ProcessState(
            name=info["name"],
            service=info["group"],
            state=info["statename"],
            pid=info["pid"],
            restarts=restarts.get(info["name"], 0),
            exit_status=info["exitstatus"],
            log=info["stdout_logfile"],
            description=info["description"],
            instance=f"{host}-{info['pid']}" if info["statename"] in LIVE_STATES else "",
        )
        for info in rpc(run).supervisor.getAllProcessInfo()
        if info["group"] != LISTENER
    ]


def count_restarts(path: Path, stdin: IO[str], stdout: IO[str]) -> None:
    """supervisord event listener: count the starts that follow an exit, per process, into ``path`` (JSON)."""
    try:
        counts: dict[str, int] = json.loads(path.read_text())
    except (FileNotFoundError, ValueError):
        counts = {}
    while True:
        stdout.write("READY\n")
        stdout.flush()
        line = stdin.readline()
        if not line:  # supervisord is gone
            return
        payload = childutils.get_headers(stdin.read(int(childutils.get_headers(line)["len"])))
        if payload.get("from_state") in _RESTARTED_FROM:
            counts[payload["processname"]] = counts.get(payload["processname"], 0) + 1
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(counts))
            os.replace(tmp, path)  # readers never see half a file
        stdout.write("RESULT 2\nOK")
        stdout.flush()


if __name__ == "__main__":
    count_restarts(Path(sys.argv[1]), sys.stdin, sys.stdout)
