"""A real stack for explorer tests: the simulator, two exact detector replicas and the explorer service."""

from __future__ import annotations

import pytest

from tapa_shared import bus
from tapatest import VENV_BIN, Processes, bus_env, wait_alive


@pytest.fixture(scope="module")
def stack(router_endpoint, bus_config, tmp_path_factory):
    procs = Processes(tmp_path_factory.mktemp("explorer-stack"))
    env = bus_env(router_endpoint, TAPA_DETECTOR_EMBEDDING="false", TAPA_SIM_LRU_SIZE="4")
    procs.start("sim", [str(VENV_BIN / "tapa-sim"), "serve", "--id", "explorer-test"], env)
    for name in ("xd1", "xd2"):
        procs.start(name, [str(VENV_BIN / "tapa-detector"), "serve", "--id", name], env)
    procs.start("explorer", [str(VENV_BIN / "tapa-explorer"), "serve", "--id", "xt"], env)
    session = bus.open_session(bus_config, "explorer-tests")
    try:
        wait_alive(session, "sim", timeout=60)
        wait_alive(session, "detector", count=2, timeout=60)
        wait_alive(session, "explorer", timeout=60)
        yield session
    finally:
        session.close()
        procs.stop_all()
