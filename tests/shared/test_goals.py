"""The goal language: text form, parser errors, formatter round trips, typing against affordances and lists."""

from __future__ import annotations

import pytest

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.goals import Condition, Goal, admissible, check_goal, format_goal, parse_goal, unlisted

KITCHEN = ["Apple", "Bowl", "Fridge", "LightSwitch", "Mug", "Cup", "Knife", "Bread", "SinkBasin", "Sink", "Faucet"]


def problems(text: str, objects: list[str] | None = None) -> list[str]:
    with pytest.raises(TapaError) as caught:
        parse_goal(text, objects)
    assert caught.value.code == ErrorCode.INVALID
    assert caught.value.message.startswith("invalid goal: ")
    return caught.value.details["problems"]


def test_lines_semicolons_and_done_read_alike_and_format_back() -> None:
    text = "placed(Apple, Fridge)\nclosed(Fridge)\nDone"
    goal = parse_goal(text)
    assert goal.conditions == (
        Condition("placed", (("Apple",), ("Fridge",))),
        Condition("closed", (("Fridge",),)),
    )
    assert parse_goal("  placed( Apple ,Fridge ) ;closed(Fridge);  ") == goal
    assert parse_goal("placed(Apple, Fridge)\n\nclosed(Fridge)\ndone\n") == goal
    assert format_goal(goal) == text
    assert parse_goal(format_goal(goal)) == goal


def test_alternatives_and_a_condition_written_twice() -> None:
    goal = parse_goal("filled(Cup|Mug); delivered(Cup | Mug); filled(Cup|Mug)")
    assert goal.conditions == (Condition("filled", (("Cup", "Mug"),)), Condition("delivered", (("Cup", "Mug"),)))
    assert format_goal(goal) == "filled(Cup|Mug)\ndelivered(Cup|Mug)\nDone"


def test_names_are_types_or_with_a_list_its_names_in_natural_words() -> None:
    assert parse_goal("off(light switch)", KITCHEN) == parse_goal("off(LightSwitch)")
    assert parse_goal("placed(apples, the fridge)", KITCHEN) == parse_goal("placed(Apple, Fridge)")
    [problem] = problems("placed(Apple, Toaster)", KITCHEN)
    assert problem == "line 1: 'Toaster' in 'placed(Apple, Toaster)' is not in the object list"
    [problem] = problems("on(Lightswitches, Apple)\n")
    assert "on takes 1 argument (toggleable), got 2" in problem
    [problem] = problems("delivered(Wibble)")
    assert problem == "line 1: 'Wibble' in 'delivered(Wibble)' is not an AI2-THOR type (e.g. LightSwitch)"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "a goal needs at least one condition"),
        ("Done", "a goal needs at least one condition"),
        ("put(Apple, Fridge)", "line 1: unknown condition 'put' (known: placed, on, off, open, closed, sliced"),
        ("on(LightSwitch)\nplaced(Apple)", "line 2: placed takes 2 arguments (pickupable, receptacle), got 1"),
        ("placed(Apple, Fridge", "line 1: 'placed(Apple, Fridge' is not a condition: write name(Object, ...)"),
        ("Step 1. Move to the fridge", "line 1: 'Step 1. Move to the fridge' is not a condition"),
        ("on(LightSwitch)\nDone\noff(Faucet)", "line 3: 'off(Faucet)' after Done"),
        ("on()", "line 1: '' in 'on()' is not an AI2-THOR type"),
        ("on(LightSwitch|)", "line 1: 'LightSwitch|' in 'on(LightSwitch|)' is not an AI2-THOR type"),
    ],
)
def test_syntax_errors_say_what_and_where(text: str, expected: str) -> None:
    assert any(p.startswith(expected) for p in problems(text)), problems(text)


def test_every_bad_line_is_reported_not_only_the_first() -> None:
    found = problems("put(Apple)\non(LightSwitch)\nplaced(Apple)")
    assert [p.split(":")[0] for p in found] == ["line 1", "line 3"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("placed(Fridge, Apple)", ["Fridge cannot be picked up", "Apple is not a receptacle"]),
        ("on(Apple)", ["Apple cannot be switched on or off"]),
        ("off(Fridge)", ["Fridge cannot be switched on or off"]),
        ("open(Mug)", ["Mug cannot be opened or closed"]),
        ("closed(LightSwitch)", ["LightSwitch cannot be opened or closed"]),
        ("sliced(Mug)", ["Mug cannot be sliced"]),
        ("filled(Plate)", ["Plate cannot be filled with liquid"]),
        ("delivered(Fridge)", ["Fridge cannot be picked up"]),
        ("placed(Bowl, Bowl)", ["nothing can be placed on or in itself"]),
        ("filled(Cup|Plate)", ["Plate cannot be filled with liquid"]),  # every alternative must afford it
        ("on(LightSwitch); off(LightSwitch|DeskLamp)", ["on(LightSwitch) contradicts off(LightSwitch|DeskLamp)"]),
        ("closed(Fridge); open(Fridge)", ["open(Fridge) contradicts closed(Fridge)"]),
    ],
)
def test_arguments_must_afford_their_role(text: str, expected: list[str]) -> None:
    found = problems(text)
    assert len(found) == len(expected)
    for problem, wanted in zip(found, expected, strict=True):
        assert wanted in problem


def test_fixture_parts_are_receptacles_through_their_basin() -> None:
    goal = parse_goal("placed(Apple, Sink); placed(SoapBar, Bathtub)")
    assert check_goal(goal) == []
    assert [c.predicate() for c in goal] == [
        ("placed", (("Apple",), ("SinkBasin", "Sink"))),
        ("placed", (("SoapBar",), ("BathtubBasin", "Bathtub"))),
    ]


def test_checking_against_a_list_names_what_is_not_listed() -> None:
    goal = Goal.from_predicates(
        [("filled", (("Cup", "Mug"),)), ("placed", (("Apple",), ("Toaster",))), ("on", (("Television",),))]
    )
    assert check_goal(goal) == []
    assert check_goal(goal, ["Mug", "Apple"]) == [
        "placed(Apple, Toaster): Toaster is not in the object list",
        "on(Television): Television is not in the object list",
    ]
    assert [(str(c), arg) for c, arg in unlisted(goal, ["Apple"])] == [
        ("filled(Cup|Mug)", ("Cup", "Mug")),
        ("placed(Apple, Toaster)", ("Toaster",)),
        ("on(Television)", ("Television",)),
    ]


def test_admissible_lists_each_role_from_the_list() -> None:
    allowed = admissible(["Apple", "Bowl", "LightSwitch", "Fridge", "Mug (blue)", "Sink"])
    assert allowed["placed"] == (("Apple", "Bowl"), ("Bowl", "Fridge", "Sink"))  # "Mug (blue)" cannot be written
    assert allowed["on"] == allowed["off"] == (("LightSwitch",),)
    assert allowed["open"] == allowed["closed"] == (("Fridge",),)
    assert allowed["filled"] == (("Bowl",),)
    assert allowed["delivered"] == (("Apple", "Bowl"),)
    assert allowed["sliced"] == (("Apple",),)  # a knife is the planner's business, not the goal's
    assert "placed" not in admissible(["Bowl"])  # the only pickupable receptacle cannot go in itself
    assert admissible(["Floor", "Window"]) == {}
