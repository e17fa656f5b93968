"""The `tapa` command without a stack: `tapa graph` (text, JSON, PNG) and bad options as usage errors."""

from __future__ import annotations

import json
import subprocess

from tapa_shared import keys
from tapatest import VENV_BIN

TAPA = str(VENV_BIN / "tapa")


def _tapa(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([TAPA, *args], capture_output=True, text=True, timeout=120)


def test_graph_prints_every_component_with_what_it_serves_and_calls():
    out = _tapa("graph")
    assert out.returncode == 0, out.stderr
    for component in keys.COMPONENTS.values():
        assert f"- id: {component.name}" in out.stdout
        for endpoint in component.serves:
            assert f"{endpoint.name}: {endpoint.template}" in out.stdout
    assert "calls: [gateway.plan, gateway.explore]" in out.stdout


def test_graph_json_names_the_endpoints_of_every_component():
    out = _tapa("graph", "--json")
    assert out.returncode == 0, out.stderr
    graph = json.loads(out.stdout)
    assert list(graph) == list(keys.COMPONENTS)
    assert graph["tapa"] == {"serves": [], "calls": ["gateway.plan", "gateway.explore"]}
    assert graph["gateway"]["serves"] == ["gateway.plan", "gateway.explore", "gateway.scene_objects"]
    assert {"explorer.explore", "planner.plan"} <= set(graph["gateway"]["calls"])
    assert graph["router"] == {"serves": [], "calls": []}


def test_graph_png_writes_a_picture(tmp_path):
    path = tmp_path / "dataflow.png"
    out = _tapa("graph", "--png", str(path))
    assert out.returncode == 0, out.stderr
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "- id: gateway" in out.stdout


def test_graph_png_into_a_missing_folder_is_a_clear_error(tmp_path):
    out = _tapa("graph", "--png", str(tmp_path / "missing" / "dataflow.png"))
    assert out.returncode == 1
    assert "missing" in out.stderr and "Traceback" not in out.stderr


def test_an_exploration_option_out_of_range_is_a_usage_error_naming_it():
    # The schema's bounds, checked before anything is sent: no router is needed to be told.
    out = _tapa("explore", "FloorPlan201", "--rotation", "0")
    assert out.returncode == 2
    assert "--rotation" in out.stderr
