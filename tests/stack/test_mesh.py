"""Two hosts as one stack (`tapa up --join`): two routers on different ports, each host its own run directory.

Host A runs the whole stack; host B joins it with detectors and a planner of its own, its router
peering with A's and B's processes talking to B's router only.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
from collections.abc import Iterator

import psutil
import pytest

from tapa_shared import bus, keys
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig
from tapatest import VENV_BIN, bus_env, free_port, wait_until

TAPA = str(VENV_BIN / "tapa")


def _env(root, **extra: str) -> dict[str, str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    return bus_env(endpoint, TAPA_ROUTER_LISTEN=endpoint, TAPA_RUN_DIR=str(root / "run"), **extra)


def _tapa(args: list[str], env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([TAPA, *args], env=env, capture_output=True, text=True, timeout=timeout)


def _hosts(env: dict[str, str]) -> dict[str, dict[str, list[str]]]:
    out = _tapa(["status", "--json"], env, 30)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)["hosts"]


def _replicas(env: dict[str, str]) -> set[str]:
    """The detector replicas that served an exploration asked of host ``env``'s router."""
    out = _tapa(["explore", "FloorPlan201", "--json"], env, 300)
    assert out.returncode == 0, out.stderr
    return {view["replica"] for view in json.loads(out.stdout)["views"]}


@pytest.fixture(scope="module")
def host_a(tmp_path_factory) -> Iterator[dict[str, str]]:
    root = tmp_path_factory.mktemp("hostA")
    env = _env(root, TAPA_GATEWAY_HTTP_PORT=str(free_port()), TAPA_GATEWAY_DB_PATH=str(root / "gw.sqlite3"))
    up = _tapa(["up", "--name", "hostA"], env)
    assert up.returncode == 0, up.stderr
    yield env
    assert _tapa(["down"], env, 60).returncode == 0


def test_joining_with_another_stacks_credentials_is_refused(host_a, tmp_path):
    strange = Credentials.create(tmp_path / "strange", [host_a["TAPA_BUS_CONNECT"]])
    env = _env(tmp_path)
    args = ["up", "--join", host_a["TAPA_BUS_CONNECT"], "--only", "detector=1", "--credentials", str(strange.folder)]
    up = _tapa(args, env, 120)
    assert up.returncode == 1
    assert f"cannot join {host_a['TAPA_BUS_CONNECT']}" in up.stderr and "Traceback" not in up.stderr
    assert not (tmp_path / "run" / "stack.pid").exists(), "nothing may start when the join is refused"
    assert "hostB" not in " ".join(_hosts(host_a))


def test_host_b_detectors_serve_host_a_and_host_a_outlives_host_b(host_a, tmp_path):
    copy = shutil.copytree(os.path.join(host_a["TAPA_RUN_DIR"], "credentials"), tmp_path / "credentials-of-A")
    env_b = _env(tmp_path)
    join = ["--join", host_a["TAPA_BUS_CONNECT"], "--credentials", str(copy)]
    up = _tapa(["up", "--name", "hostB", *join, "--only", "detector=2,planner=1", "--json"], env_b)
    try:
        assert up.returncode == 0, up.stderr
        assert {s: len(ids) for s, ids in json.loads(up.stdout)["alive"].items()} == {
            "router": 1,
            "detector": 2,
            "planner": 1,
        }
        # Every host's services, seen from either router.
        for env in (host_a, env_b):
            hosts = _hosts(env)
            assert {s: len(ids) for s, ids in hosts["hostB"].items()} == {"router": 1, "detector": 2, "planner": 1}
            assert {"router", "sim", "detector", "explorer", "planner", "gateway"} <= set(hosts["hostA"])
        assert any(r.startswith("hostB-") for r in _replicas(host_a)), "host B's detectors served host A"
        # B's router holds B's processes to their rights: a detector there cannot pose as the gateway.
        password = Credentials(copy).password("detector")
        login = BusConfig(connect=[env_b["TAPA_BUS_CONNECT"]], user="detector", password=password)
        with bus.open_session(login, "impostor") as impostor:
            fake = impostor.liveliness().declare_token(keys.alive("gateway", "hostB-1"))
            own = impostor.liveliness().declare_token(keys.alive("detector", "hostB-1"))
            assert wait_until(lambda: "hostB-1" in _hosts(host_a)["hostB"].get("detector", []), timeout=30, step=0.5)
            assert "gateway" not in _hosts(host_a)["hostB"], "a detector on host B posed as the gateway"
            fake.undeclare()
            own.undeclare()
        for env in (host_a, env_b):  # a plan through either router
            plan = _tapa(["plan", "Turn on the TV", "--objects", "Television,Sofa", "--json"], env, 120)
            assert plan.returncode == 0, plan.stderr
            assert json.loads(plan.stdout)["plan"]["steps"]

        # Host B goes away: its supervisor first (or it would restart the router), then its router.
        supervised = {p["name"]: p["pid"] for p in json.loads(_tapa(["status", "--json"], env_b).stdout)["supervised"]}
        psutil.Process(int((tmp_path / "run" / "stack.pid").read_text())).send_signal(signal.SIGKILL)
        os.kill(supervised["router"], signal.SIGKILL)
        assert wait_until(lambda: "hostB" not in _hosts(host_a), timeout=30, step=0.5), "host B's tokens stayed"
        assert {r.split("-")[0] for r in _replicas(host_a)} == {"hostA"}, "host A serves with its own replicas"
        plan = _tapa(["plan", "Turn on the TV", "--objects", "Television,Sofa"], host_a, 120)
        assert plan.returncode == 0, plan.stderr
    finally:
        down = _tapa(["down"], env_b, 60)
    assert down.returncode == 0 and "stack stopped" in down.stderr
    _, left = psutil.wait_procs([psutil.Process(pid) for pid in supervised.values() if psutil.pid_exists(pid)], 5)
    assert not left, "host B's services left running"
