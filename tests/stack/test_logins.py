"""`tapa login` on a running stack: an outside client plans through the gateway from the file alone.

The client is what a robot's own stack would be: plain Zenoh and msgpack, its session opened with
``zenoh.Config.from_file`` on the file 'tapa login create' printed; the router learns logins by
being restarted, and they outlive 'tapa down' / 'tapa up'.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import msgpack
import zenoh

from tapatest import VENV_BIN, bus_env, free_port

TAPA = str(VENV_BIN / "tapa")


def _tapa(args: list[str], env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([TAPA, *args], env=env, capture_output=True, text=True, timeout=timeout)


def _ask(path: str, request: dict) -> dict:
    """The gateway's last answer to ``request`` on tapa/plan, asked from the login file at ``path``."""
    with zenoh.open(zenoh.Config.from_file(path)) as z:
        replies = list(
            z.get("tapa/plan", payload=msgpack.packb(request), consolidation=zenoh.ConsolidationMode.NONE, timeout=120)
        )
    assert replies, "nobody answered tapa/plan"
    final = replies[-1]
    sample = final.ok if final.ok is not None else final.err
    return msgpack.unpackb(sample.payload.to_bytes())


def _refused(path: str) -> bool:
    try:
        zenoh.open(zenoh.Config.from_file(path)).close()
    except zenoh.ZError as exc:
        return "Unable to connect" in str(exc)
    return False


def test_logins_plan_through_the_gateway_survive_down_and_up_and_a_revoked_one_is_refused(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = bus_env(
        endpoint,
        TAPA_ROUTER_LISTEN=endpoint,
        TAPA_GATEWAY_HTTP_PORT=str(free_port()),
        TAPA_GATEWAY_DB_PATH=str(tmp_path / "gw.sqlite3"),
        TAPA_RUN_DIR=str(tmp_path / "run"),
    )
    # Before the stack: the login is written and let in at 'tapa up'.
    early = _tapa(["login", "create", "robot"], env, 60)
    assert early.returncode == 0 and "next 'tapa up'" in early.stderr, early.stderr
    robot = early.stdout.strip()
    assert Path(robot) == tmp_path / "run" / "logins" / "robot.json5"
    up = _tapa(["up", "--only", "planner=1,gateway=1"], env)
    try:
        assert up.returncode == 0, up.stderr
        plan = _ask(robot, {"instruction": "Turn on the TV", "objects": ["Television", "RemoteControl", "Sofa"]})
        assert plan["plan"]["steps"], plan
        # With the stack running: the router is restarted to learn the login, the services come back by themselves.
        made = _tapa(["login", "create", "arm", "--json"], env, 120)
        assert made.returncode == 0, made.stderr
        assert json.loads(made.stdout)["router"] == "restarted"
        print(made.stderr.strip().splitlines()[-1])  # how long the stack took to be whole again
        arm = json.loads(made.stdout)["file"]
        assert _ask(arm, {"instruction": "Turn on the TV", "objects": ["Television", "Sofa"]})["plan"]["steps"]
        status = _tapa(["status", "--json"], env, 30)
        assert status.returncode == 0, status.stderr
        report = json.loads(status.stdout)
        assert [login["name"] for login in report["logins"]] == ["arm", "robot"]
        assert report["restarts"]["router"] == 0, "a restart for logins is not a crash"
        for path in (robot, arm):
            password = json.loads(zenoh.Config.from_file(path).get_json("transport/auth/usrpwd/password"))
            assert password not in status.stdout
        text = _tapa(["status"], env, 30)
        assert "logins: arm (created" in text.stdout and "robot (created" in text.stdout, text.stdout
        held = tmp_path / "held-robot.json5"  # the file as the robot keeps it
        shutil.copy(robot, held)
        revoked = _tapa(["login", "revoke", "robot"], env, 120)
        assert revoked.returncode == 0, revoked.stderr
        assert _refused(str(held)), "a revoked login still gets in"
    finally:
        assert _tapa(["down"], env, 60).returncode == 0
    # Logins outlive 'tapa down' (which removes the credentials) and are let in again by 'tapa up'.
    assert Path(arm).exists()
    up = _tapa(["up", "--only", "gateway=1"], env)
    try:
        assert up.returncode == 0, up.stderr
        answer = _ask(arm, {"instruction": "Turn on the TV"})  # neither scene nor objects: the gateway says so
        assert answer["code"] == "invalid" and "objects" in answer["message"], answer
    finally:
        assert _tapa(["down"], env, 60).returncode == 0
