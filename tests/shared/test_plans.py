"""The shared plan text format: names, formatting, parsing free text, round trips."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tapa_shared.plans import (
    PERSON,
    format_plan,
    format_step,
    natural_name,
    parse_plan,
    resolve_name,
)
from tapa_shared.schemas import ATOMIC_ACTIONS, PlanStep

LIVING = ["Television", "RemoteControl", "Sofa", "TVStand", "CounterTop", "DeskLamp", "Mug", "Wine"]


@pytest.mark.parametrize(
    ("object_type", "natural"),
    [
        ("CounterTop", "counter top"),
        ("TVStand", "TV stand"),
        ("Television", "television"),
        ("RemoteControl", "remote control"),
        ("CD", "CD"),
        ("CDPlayer", "CD player"),
        ("Mug2", "mug 2"),
        ("Shelf_Unit", "shelf unit"),
        ("wine glass", "wine glass"),
        ("  Sofa  ", "sofa"),
        ("Café Table", "café table"),
        ("", ""),
    ],
)
def test_natural_name(object_type: str, natural: str) -> None:
    assert natural_name(object_type) == natural
    assert natural_name(natural) == natural  # idempotent


@pytest.mark.parametrize(
    ("written", "expected"),
    [
        ("remote control", "RemoteControl"),
        ("Remote Control", "RemoteControl"),
        ("remotecontrol", "RemoteControl"),
        ("RemoteControl", "RemoteControl"),
        ("the remote control", "RemoteControl"),
        ("tv stand", "TVStand"),
        ("counter tops", "CounterTop"),
        ("knife", None),
        ("", None),
    ],
)
def test_resolve_name(written: str, expected: str | None) -> None:
    assert resolve_name(written, LIVING) == expected


def test_format_step_paper_format() -> None:
    assert format_step(3, "Pour", ["Wine", "Mug"], "Pour the wine into the mug") == (
        "Step 3. Pour the wine into the mug (Target: wine, mug)"
    )
    # The action is added when the sentence lacks it; parentheses cannot travel in the text.
    assert format_step(1, "Grasp", ["RemoteControl"], "the remote (on the sofa)") == (
        "Step 1. Grasp the remote on the sofa (Target: remote control)"
    )
    assert format_step(2, "Move", [], "Move forward") == "Step 2. Move forward"


def test_format_plan_ends_with_done() -> None:
    steps = [PlanStep(index=1, action="Grasp", targets=["Mug"], text="Grasp the mug")]
    assert format_plan(steps) == "Step 1. Grasp the mug (Target: mug)\nDone"
    assert format_plan([]) == "Done"


def test_parse_paper_format() -> None:
    text = (
        "Step 1. Move to the TV stand (Target: TV stand)\n"
        "Step 2. Press the power button of the television (Target: Television)\n"
        "Step 3. Grasp the remote (Target: remote control, knife)\n"
        "Done\n"
        "Step 4. Pour nonsense after done (Target: wine)\n"
    )
    plan = parse_plan(text, LIVING)
    assert plan.done
    assert [s.action for s in plan.steps] == ["Move", "Press", "Grasp"]
    assert [s.targets for s in plan.steps] == [["TVStand"], ["Television"], ["RemoteControl"]]
    assert plan.steps[0].text == "Move to the TV stand"
    assert plan.unknown_targets == ["knife"]
    assert plan.unparsable == []


def test_parse_numbered_list_and_step_colon_variants() -> None:
    text = (
        "Here is the plan:\n"
        "1. Walk over and grasp the remote control.\n"
        "2) pressing the television button\n"
        "Step 3: Place the mugs on the counter top\n"
        "- Step 4 - release it\n"
        "5. Think about life\n"
    )
    plan = parse_plan(text, LIVING)
    assert not plan.done
    assert [(s.index, s.action) for s in plan.steps] == [(1, "Grasp"), (2, "Press"), (3, "Place"), (4, "Release")]
    assert plan.steps[0].targets == ["RemoteControl"]
    assert plan.steps[1].targets == ["Television"]
    assert plan.steps[2].targets == ["Mug", "CounterTop"]
    assert plan.steps[3].targets == []
    assert plan.unparsable == ["Here is the plan:", "5. Think about life"]


def test_parse_person_and_bare_target_clause() -> None:
    plan = parse_plan("Step 1. Release the mug to the user. Target: Mug and Person", LIVING)
    assert plan.steps[0].targets == ["Mug", PERSON]
    assert plan.steps[0].text == "Release the mug to the user"


@pytest.mark.parametrize(
    "text",
    ["", "\n\n", "lorem ipsum dolor", '{"steps": []}', "Step. Grasp", "((((", "Step 1. (Target: mug)", "\x00\ufffd"],
)
def test_parse_unknown_format_yields_no_steps(text: str) -> None:
    plan = parse_plan(text, LIVING)
    assert plan.steps == []
    assert plan.unparsable == [line.strip() for line in text.splitlines() if line.strip()]


_WORDS = st.sampled_from(["the", "on", "to", "into", "near", "slowly", "it", "left", "big", "now", "over", "x2"])
_TYPE_PARTS = st.sampled_from(["Counter", "Top", "TV", "Stand", "Remote", "Control", "Mug", "Lamp", "Desk", "Wine"])
_TYPES = st.lists(st.lists(_TYPE_PARTS, min_size=1, max_size=3).map("".join), min_size=1, max_size=8)


@st.composite
def _plans(draw: st.DrawFn) -> tuple[list[str], list[PlanStep]]:
    objects = list(dict.fromkeys(draw(_TYPES)))
    # Distinct types may share a written form ("TVStand", "TvStand"); keep one of each.
    seen: dict[str, str] = {}
    for obj in objects:
        seen.setdefault(natural_name(obj).casefold().replace(" ", ""), obj)
    objects = list(seen.values())
    steps = []
    for index in range(1, draw(st.integers(0, 15)) + 1):
        action = draw(st.sampled_from(ATOMIC_ACTIONS))
        words = draw(st.lists(_WORDS, max_size=6))
        targets = draw(st.lists(st.sampled_from([*objects, PERSON]), min_size=1, max_size=3, unique=True))
        steps.append(PlanStep(index=index, action=action, targets=targets, text=" ".join([action, *words])))
    return objects, steps


@settings(max_examples=200, deadline=None)
@given(_plans())
def test_format_then_parse_round_trips(plan: tuple[list[str], list[PlanStep]]) -> None:
    objects, steps = plan
    parsed = parse_plan(format_plan(steps), objects)
    assert parsed.steps == steps
    assert parsed.done
    assert parsed.unknown_targets == [] and parsed.unparsable == []


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300), st.lists(st.text(min_size=1, max_size=20), max_size=5))
def test_parse_never_raises(text: str, objects: list[str]) -> None:
    plan = parse_plan(text, objects)
    for step in plan.steps:
        assert step.action in ATOMIC_ACTIONS
        assert all(t in objects or t == PERSON for t in step.targets)


def test_reserved_punctuation_and_and_in_names() -> None:
    objects = ["Lamp (old)", "Salt and Pepper", "Mug, blue", "Bowl"]
    assert [natural_name(o) for o in objects] == ["lamp old", "salt and pepper", "mug blue", "bowl"]
    steps = [PlanStep(index=1, action="Grasp", targets=objects, text="Grasp them all")]
    assert parse_plan(format_plan(steps), objects).steps == steps
    plan = parse_plan("Step 1. Grasp both (Target: bowl and lamp old)", objects)
    assert plan.steps[0].targets == ["Bowl", "Lamp (old)"]


def test_quotes_are_stripped_unless_a_listed_name_has_them() -> None:
    objects = ['Mug "A"', "Bowl", "'Vase'"]
    steps = [PlanStep(index=1, action="Grasp", targets=objects, text="Grasp them all")]
    assert parse_plan(format_plan(steps), objects).steps == steps
    plan = parse_plan("Step 1. Grasp the bowl (Target: \"bowl\", 'person', `knife`)", objects)
    assert plan.steps[0].targets == ["Bowl", PERSON] and plan.unknown_targets == ["knife"]


def test_render_objects() -> None:
    from tapa_shared.plans import render_objects

    assert render_objects(["Television", "RemoteControl", "TVStand", "Television", "()"]) == (
        "television, remote control, TV stand"
    )
