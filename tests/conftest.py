"""Fixtures shared by every test: a real Zenoh router on a free loopback port, and real processes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tapa_shared import bus
from tapa_shared.config import BusConfig, RouterConfig
from tapatest import Processes, Stack, free_port


@pytest.fixture(scope="session")
def router_endpoint() -> Iterator[str]:
    """A Zenoh router (in this process) shared by the whole test session."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = bus.open_router(RouterConfig(listen=[endpoint]))
    yield endpoint
    session.close()


@pytest.fixture(scope="session")
def bus_config(router_endpoint: str) -> BusConfig:
    return BusConfig(connect=[router_endpoint], connect_timeout_s=10.0)


@pytest.fixture
def session(bus_config: BusConfig):
    s = bus.open_session(bus_config, "test-client")
    yield s
    s.close()


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """The whole stack (own router, every service, gateway HTTP) as real processes, one per test module."""
    s = Stack(tmp_path_factory.mktemp("stack"))
    s.start_all(lambda: bus.open_session(BusConfig(connect=[s.endpoint], connect_timeout_s=30), "test"))
    yield s
    s.stop()


@pytest.fixture
def client(stack: Stack):
    """A Zenoh session on the module's stack."""
    session = bus.open_session(BusConfig(connect=[stack.endpoint], connect_timeout_s=10), "test-client")
    yield session
    session.close()
