"""`tapa up / status / down`: the embedded stack under honcho, as a user runs it."""

from __future__ import annotations

import json
import os
import subprocess

import psutil
import pytest

from tapa_shared import bus
from tapa_shared.config import BusConfig
from tapa_shared.errors import TapaError
from tapatest import VENV_BIN, bus_env, free_port

TAPA = str(VENV_BIN / "tapa")


def _env(tmp_path, **extra) -> dict[str, str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    return bus_env(
        endpoint,
        TAPA_ROUTER_LISTEN=endpoint,
        TAPA_GATEWAY_HTTP_PORT=str(free_port()),
        TAPA_GATEWAY_DB_PATH=str(tmp_path / "gw.sqlite3"),
        TAPA_RUN_DIR=str(tmp_path / "run"),
        **extra,
    )


def _tapa(args: list[str], env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([TAPA, *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_up_status_down_with_two_detectors_and_two_planners(tmp_path):
    env = _env(tmp_path)
    up = _tapa(["up", "--detectors", "2", "--planners", "2", "--json"], env)
    try:
        assert up.returncode == 0, up.stderr
        alive = json.loads(up.stdout)["alive"]
        assert len(alive["detector"]) == 2 and len(alive["planner"]) == 2
        assert all(alive[s] for s in ("sim", "explorer", "gateway"))
        status = _tapa(["status", "--json"], env, 30)
        assert status.returncode == 0
        assert len(json.loads(status.stdout)["detector"]) == 2 and len(json.loads(status.stdout)["planner"]) == 2
        family = [psutil.Process(int((tmp_path / "run" / "stack.pid").read_text()))]
        family += family[0].children(recursive=True)
        assert _tapa(["up"], env, 30).returncode == 1, "a second 'up' must refuse while a stack runs"
        # Access control is on: the CLI logs in from the run directory, a process without a password cannot.
        plan = _tapa(["plan", "Turn on the TV", "--objects", "Television,Sofa", "--json"], env, 120)
        assert plan.returncode == 0, plan.stderr
        assert json.loads(plan.stdout)["plan"]["steps"]
        anonymous = BusConfig(connect=[env["TAPA_BUS_CONNECT"]], connect_timeout_s=2)
        with pytest.raises(TapaError):
            bus.open_session(anonymous, "intruder").close()
    finally:
        down = _tapa(["down"], env, 60)
    assert down.returncode == 0
    _, alive_after = psutil.wait_procs(family, timeout=5)
    assert not alive_after, "processes left behind by 'tapa down'"
    assert _tapa(["status"], env, 30).returncode == 1


def test_up_insecure_needs_no_password(tmp_path):
    env = _env(tmp_path)
    up = _tapa(["up", "--insecure", "--timeout", "120"], env)
    try:
        assert up.returncode == 0, up.stderr
        assert "WARNING" in up.stderr and "--insecure" in up.stderr
        assert not (tmp_path / "run" / "credentials").exists()
        session = bus.open_session(BusConfig(connect=[env["TAPA_BUS_CONNECT"]], connect_timeout_s=5), "anyone")
        session.close()
    finally:
        assert _tapa(["down"], env, 60).returncode == 0


def test_up_names_the_service_that_did_not_come_up(tmp_path):
    env = _env(tmp_path, TAPA_PLANNER_MODEL_PATH=str(tmp_path / "missing.gguf"))
    up = _tapa(["up", "--timeout", "60"], env)
    assert up.returncode == 1
    assert "planner.1 exited with code 1" in up.stderr and str(tmp_path / "run" / "stack.log") in up.stderr
    assert not os.path.exists(tmp_path / "run" / "stack.pid"), "a failed 'up' must not leave a stack behind"
