"""Planner fixtures: the real shipped model, loaded once per test module."""

from __future__ import annotations

from pathlib import Path

import pytest

from tapa_planner.config import PlannerConfig
from tapa_planner.models import model_file
from tapa_planner.planner import Planner


@pytest.fixture(scope="module")
def planner() -> Planner:
    # The request bound is the service's guard against a runaway decode, not what a test measures: on a busy
    # machine a plan may take minutes.
    return Planner(PlannerConfig(request_timeout_s=600))


@pytest.fixture(scope="session")
def shipped_model() -> Path:
    return model_file(PlannerConfig())
