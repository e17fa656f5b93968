"""Endpoints as data: keys from templates, parts by name, and the key space's own consistency."""

from __future__ import annotations

import re

import pytest

from tapa_shared import dataflow, keys
from tapa_shared.endpoint import Endpoint, check_chunk
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ScenesReply, ScenesRequest
from tapatest import ROOT


def test_key_expr_and_parse_round_trip() -> None:
    e = keys.SIM_FRAME
    assert e.parts == ("scene",) and not e.replicated
    assert e.key(scene="FloorPlan21") == "tapa/sim/FloorPlan21/frame"
    assert e.expr() == "tapa/sim/*/frame"
    assert e.parse("tapa/sim/FloorPlan21/frame") == {"scene": "FloorPlan21"}
    assert keys.DETECTOR_DETECT.replicated
    assert keys.DETECTOR_DETECT.expr(replica="det1") == "tapa/detector/det1/detect"


@pytest.mark.parametrize("key", ["tapa/**", "tapa/sim/*/frame", "tapa/sim/a/b/frame", "tapa/sim/frame", "x"])
def test_parse_refuses_what_is_not_a_concrete_key(key: str) -> None:
    with pytest.raises(TapaError) as info:
        keys.SIM_FRAME.parse(key)
    assert info.value.code == ErrorCode.INVALID and "tapa/sim/{scene}/frame" in info.value.message


@pytest.mark.parametrize("value", ["FloorPlan1\n", "a/b", "*", "", "rogue~1", "$x", "a b"])
def test_a_chunk_is_letters_digits_and_three_marks(value: str) -> None:
    with pytest.raises(ValueError):
        check_chunk(value, "scene")
    with pytest.raises(ValueError):
        keys.SIM_FRAME.key(scene=value)


def test_key_needs_exactly_its_parts() -> None:
    with pytest.raises(ValueError, match="scene"):
        keys.SIM_FRAME.key()
    with pytest.raises(ValueError, match="scene"):
        keys.SIM_FRAME.key(scene="FloorPlan1", replica="r")


def test_endpoints_are_unique_and_owned_by_components() -> None:
    assert len({e.name for e in keys.ENDPOINTS}) == len(keys.ENDPOINTS)
    assert len({e.expr() for e in keys.ENDPOINTS}) == len(keys.ENDPOINTS)
    for e in keys.ENDPOINTS:
        assert e.owner in keys.COMPONENTS and e in keys.COMPONENTS[e.owner].serves
        assert e.name.startswith(f"{e.owner}.")
    for component in keys.COMPONENTS.values():
        assert set(component.calls) <= set(keys.ENDPOINTS), component.name
        assert not set(component.calls) & set(component.serves), f"{component.name} calls itself"


def test_the_dataflow_has_no_cycle_and_names_every_component() -> None:
    rows = dataflow.layers()
    assert sorted(n for row in rows for n in row) == sorted(keys.COMPONENTS)
    depth = {name: r for r, row in enumerate(rows) for name in row}
    for caller, callee, _ in dataflow.edges():
        assert depth[caller] < depth[callee], f"{caller} -> {callee} goes upwards"
    text = dataflow.text()
    assert all(f"id: {name}" in text for name in keys.COMPONENTS)
    assert all(e.template in text for e in keys.ENDPOINTS)


def test_the_key_table_is_the_declared_key_space() -> None:
    architecture = (ROOT / "docs" / "architecture.md").read_text()
    table = keys.key_table()
    assert table in architecture, "docs/architecture.md's key table differs from keys.key_table(); paste it again"


def test_no_service_writes_a_key_by_hand() -> None:
    """Keys come from the declarations: no literal 'tapa/...' key strings in service code."""
    literal = re.compile(r"""["']tapa/[a-z]""")
    offenders = [
        f"{path.relative_to(ROOT)}:{n}"
        for folder in ("services", "eval", "train")
        for path in (ROOT / folder).rglob("*.py")
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if literal.search(line) and not line.lstrip().startswith("#")
    ]
    assert not offenders, offenders


def test_a_declaration_is_all_it_takes() -> None:
    custom = Endpoint("lab.count", "lab/{room}/count", ScenesRequest, ScenesReply, "lab", "count things")
    assert custom.key(room="r1") == "lab/r1/count" and custom.parse("lab/r1/count") == {"room": "r1"}
