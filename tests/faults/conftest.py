"""Fixtures of the fault suite: one whole stack per test worker for the tests that only send it bad input.

Tests that kill or restart a part of the stack start their own (``stack`` in ``tests/conftest.py``);
the rest share ``fault_stack`` so the suite pays for one start-up per worker, not one per module.
"""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from faulttest import PROCESSES

from tapa_shared import bus
from tapa_shared.config import BusConfig
from tapatest import Stack, wait_alive


@pytest.fixture(scope="session")
def fault_stack(tmp_path_factory) -> Iterator[Stack]:
    s = Stack(tmp_path_factory.mktemp("fault-stack"), extra_env={"TAPA_DETECTOR_EMBEDDING": "false"})
    s.start_all(lambda: bus.open_session(BusConfig(connect=[s.endpoint], connect_timeout_s=30), "faults"))
    yield s
    s.stop()


@pytest.fixture
def fault_client(fault_stack: Stack):
    """A session on the fault stack, after starting again any process that something outside the suite
    stopped cleanly (exit 0: a SIGTERM; no payload can cause one). Crashes are not undone: see
    ``faulttest.failed``."""
    session = bus.open_session(BusConfig(connect=[fault_stack.endpoint], connect_timeout_s=10), "fault-client")
    for name, instance in PROCESSES.items():
        if fault_stack.procs.procs[name].poll() == 0:
            fault_stack.start(name, instance)
            wait_alive(session, name.split(".")[0], timeout=120)
    yield session
    session.close()


@pytest.fixture
def fault_http(fault_stack: Stack) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=fault_stack.url, timeout=300) as c:
        yield c
