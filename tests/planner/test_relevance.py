"""The list as the prompt shows it: ordered by relevance, trimmed without losing a needed object."""

from __future__ import annotations

import pytest

from tapa_planner.relevance import prompt_objects, tiers
from tapa_shared.errors import TapaError

KITCHEN = ["Apple", "Bowl", "Cabinet", "CoffeeMachine", "CounterTop", "Faucet", "Fridge", "Knife", "LightSwitch",
           "Mug", "Plate", "Sink", "Spatula", "Toaster", "Tomato"]  # fmt: skip


def test_named_and_implied_objects_come_first_then_what_the_verbs_act_on():
    tier = tiers("Slice the tomato and put it on the plate", KITCHEN)
    assert tier["Tomato"] == tier["Plate"] == tier["Knife"] == 0  # named, named, implied
    assert tier["Apple"] == 1  # sliceable: what cutting acts on
    assert tier["CounterTop"] == 1  # a receptacle: what putting acts on
    assert tier["Spatula"] == 2
    ranked = prompt_objects("Slice the tomato and put it on the plate", KITCHEN, "relevance", 0)
    assert ranked[:3] == ["Knife", "Plate", "Tomato"] and ranked[-1] == "Spatula"
    assert sorted(ranked) == sorted(KITCHEN)


def test_given_order_is_kept_and_trimming_never_drops_a_need():
    assert prompt_objects("It's dark in here", KITCHEN, "given", 0) == KITCHEN
    trimmed = prompt_objects("It's dark in here", KITCHEN, "given", 4)
    assert len(trimmed) == 4 and "LightSwitch" in trimmed
    assert trimmed == [o for o in KITCHEN if o in trimmed]  # still in the given order
    many = prompt_objects("Put the apple, the mug and the tomato in the fridge", KITCHEN, "relevance", 2)
    assert set(many) == {"Apple", "Mug", "Tomato", "Fridge"}  # more needs than the limit: all kept


def test_an_unknown_order_is_refused():
    with pytest.raises(TapaError, match="list_order 'random' is unknown"):
        prompt_objects("x", KITCHEN, "random", 0)
