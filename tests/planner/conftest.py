"""Planner fixtures: the real shipped model, loaded once per test module."""

from __future__ import annotations

from pathlib import Path

import pytest
from tapa_planner.config import PlannerConfig
from tapa_planner.models import model_file
from tapa_planner.planner import Planner

# One decoding thread: with the 2 cores shared by other tests, two llama.cpp threads that
# spin-wait on each other are many times slower than one (measured: 8 tok/s vs a timeout).
TEST_CONFIG = PlannerConfig(n_threads=1)


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner(TEST_CONFIG)


@pytest.fixture(scope="session")
def shipped_model() -> Path:
    return model_file(PlannerConfig())
