"""Object lists for the planner: the explorer over the bus (sim + exact detector + explorer as real
processes), and the --objects specs."""

from __future__ import annotations

import json
import subprocess

import pytest

from tapa_eval.runner import parse_object_source
from tapa_shared import bus
from tapatest import ROOT, VENV_BIN, Processes, bus_env, wait_alive

VALIDATION = ROOT / "eval" / "tasks" / "validation.jsonl"


def test_object_specs(tmp_path):
    assert parse_object_source("truth").kind == "truth" and parse_object_source("none").kind == "none"
    spec = parse_object_source("explore:traversal:grid=0.25,rotation=60", seed=4)
    assert (spec.strategy, spec.params.grid, spec.params.rotation, spec.params.seed) == ("traversal", 0.25, 60, 4)
    lists = tmp_path / "lists.json"
    lists.write_text(json.dumps({"FloorPlan21": ["Mug", "CoffeeMachine"]}))
    assert parse_object_source(f"file:{lists}").lists == {"FloorPlan21": ["Mug", "CoffeeMachine"]}
    for bad in ("everything", "explore:sideways", "explore:random:ratio", "explore:random:ratio=500", "file:/nope"):
        with pytest.raises(ValueError):
            parse_object_source(bad)


@pytest.fixture(scope="module")
def explorer(sim, router_endpoint, bus_config, tmp_path_factory):
    procs = Processes(tmp_path_factory.mktemp("eval-explorer"))
    env = bus_env(router_endpoint, TAPA_DETECTOR_EMBEDDING="false")
    procs.start("detector", [str(VENV_BIN / "tapa-detector"), "serve", "--id", "eval-det"], env)
    procs.start("explorer", [str(VENV_BIN / "tapa-explorer"), "serve", "--id", "eval-exp"], env)
    session = bus.open_session(bus_config, "eval-explorer-test")
    try:
        wait_alive(session, "detector", timeout=60)
        wait_alive(session, "explorer", timeout=60)
        yield router_endpoint
    finally:
        session.close()
        procs.stop_all()


def test_run_with_explored_object_lists(explorer):
    args = [str(VENV_BIN / "tapa-eval"), "run", "--tasks", str(VALIDATION), "--limit", "2", "--planner", "reference"]
    args += ["--objects", "explore:centre:rotation=60", "--json"]
    out = subprocess.run(args, env=bus_env(explorer), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["run"]["objects"] == "explore:centre:rotation=60"
    assert res["summary"]["mean_images"] == 6.0  # the paper's "overall centre": one point, 360/60 views
    assert res["summary"]["success_rate"] == 1.0
