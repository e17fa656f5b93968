"""Fixtures for TaPA-Bench tests: a real simulator process, and ground truth fetched from it over the bus."""

from __future__ import annotations

import pytest

from tapa_eval.remote import Remote
from tapatest import VENV_BIN, Processes, bus_env, wait_alive


@pytest.fixture(scope="module")
def sim(router_endpoint, bus_config, tmp_path_factory):
    """A real ``tapa-sim serve`` on the test router; yields a Remote (the benchmark's own bus client)."""
    procs = Processes(tmp_path_factory.mktemp("eval-sim"))
    procs.start("sim", [str(VENV_BIN / "tapa-sim"), "serve", "--id", "eval-test"], bus_env(router_endpoint))
    remote = Remote(bus_config)
    try:
        wait_alive(remote.session, "sim", timeout=60)
        yield remote
    finally:
        remote.close()
        procs.stop_all()


@pytest.fixture(scope="module")
def truth(sim):
    """Ground truth of a scene by id (cached by the Remote)."""
    return sim.truth
