"""The symbolic executor, action by action: preconditions (counterfactual reasons) and effects."""

from __future__ import annotations

import pytest
from evalminis import kitchen, obj

from tapa_eval.aliases import resolve
from tapa_shared.actions import World


def act(world: World, action: str, *names: str, text: str = ""):
    return world.step(action, text or f"{action} {' '.join(names)}", [resolve(n) for n in names])


@pytest.fixture
def world() -> World:
    return World(kitchen())


def thing(world: World, object_type: str, n: int = 0):
    return world.things[f"{object_type}|{n}"]


def test_move_sets_where_the_agent_stands(world):
    assert act(world, "Move", "fridge").status == "ok"
    assert world.holds("at", [("Fridge",)])
    assert act(world, "Move", "person").status == "ok"
    assert world.at == "person"
    assert act(world, "Move").status == "ok"  # no target: nowhere new, not an error


def test_grasp_needs_a_pickupable_object_and_a_free_hand(world):
    cf = act(world, "Grasp", "fridge")
    assert cf.status == "counterfactual" and "cannot be picked up" in cf.reason
    assert act(world, "Grasp", "apple").status == "ok"
    assert act(world, "Grasp", "bread").status == "ok"
    full = act(world, "Grasp", "mug")
    assert full.status == "counterfactual" and "both hands are full" in full.reason
    assert world.holds("holding", [("Apple",)]) and world.holds("holding", [("Bread",)])
    assert not world.holds("holding", [("Mug",)])
    assert thing(world, "Apple").parents == []  # lifted off the counter


def test_grasp_of_an_object_in_a_closed_fridge_is_allowed(world):
    # Planners are told which objects exist, never where: the judge does not ask them to search.
    assert act(world, "Grasp", "egg").status == "ok"


def test_release_puts_the_object_where_the_agent_stands(world):
    cf = act(world, "Release", "apple")
    assert cf.status == "counterfactual" and "not held" in cf.reason
    assert act(world, "Release").status == "counterfactual"  # nothing held at all
    act(world, "Grasp", "apple")
    act(world, "Move", "plate")
    assert act(world, "Release", "apple").status == "ok"
    assert world.holds("placed", [("Apple",), ("Plate",)])
    assert world.hands == []
    act(world, "Grasp", "bread")
    act(world, "Move", "light switch")  # not a receptacle: the bread falls to the floor
    assert act(world, "Release").status == "ok"
    assert world.holds("placed", [("Bread",), ("Floor",)])


def test_release_at_the_person_delivers(world):
    act(world, "Grasp", "apple")
    act(world, "Move", "person")
    assert act(world, "Release", "apple").status == "ok"
    assert world.holds("delivered", [("Apple",)])


def test_holding_at_the_person_counts_as_delivered(world):
    act(world, "Grasp", "apple")
    act(world, "Move", "person")
    assert world.holds("delivered", [("Apple",)])


def test_lift_needs_the_object_held(world):
    cf = act(world, "Lift", "pot")
    assert cf.status == "counterfactual" and "Pot is not held" in cf.reason
    act(world, "Grasp", "pot")
    assert act(world, "Lift", "pot").status == "ok"


def test_place_needs_the_object_held_and_a_receptacle(world):
    cf = act(world, "Place", "apple", "plate")
    assert cf.status == "counterfactual" and "Apple is not held" in cf.reason
    act(world, "Grasp", "apple")
    not_receptacle = act(world, "Place", "apple", "light switch")
    assert not_receptacle.status == "counterfactual" and "not a receptacle" in not_receptacle.reason
    assert act(world, "Place", "apple", "plate").status == "ok"
    assert world.holds("placed", [("Apple",), ("Plate",)]) and world.hands == []


def test_place_into_a_closed_receptacle_is_counterfactual(world):
    act(world, "Grasp", "apple")
    closed = act(world, "Place", "apple", "fridge")
    assert closed.status == "counterfactual" and "Fridge is closed" in closed.reason
    act(world, "Pull", "fridge")
    assert act(world, "Place", "apple", "fridge").status == "ok"
    assert world.holds("placed", [("Apple",), ("Fridge",)])


def test_place_onto_a_held_object_is_counterfactual(world):
    act(world, "Grasp", "apple")
    act(world, "Grasp", "plate")
    cf = act(world, "Place", "apple", "plate")
    assert cf.status == "counterfactual" and "in hand" in cf.reason


def test_place_with_one_target_uses_the_held_object_or_where_the_agent_stands(world):
    act(world, "Grasp", "apple")
    assert act(world, "Place", "plate").status == "ok"  # the held apple goes onto the named plate
    assert world.holds("placed", [("Apple",), ("Plate",)])
    act(world, "Grasp", "bread")
    nowhere = act(world, "Place", "bread")
    assert nowhere.status == "counterfactual" and "no receptacle" in nowhere.reason
    act(world, "Move", "counter")
    assert act(world, "Place", "bread").status == "ok"
    assert world.holds("placed", [("Bread",), ("CounterTop",)])


def test_place_to_the_person_delivers(world):
    act(world, "Grasp", "apple")
    assert act(world, "Place", "apple", "person").status == "ok"
    assert world.holds("delivered", [("Apple",)])


def test_rotate_switches_rotary_controls_only(world):
    assert act(world, "Rotate", "stove knob", text="Rotate the stove knob to turn on the burner").status == "ok"
    assert world.holds("on", [("StoveKnob",)])
    assert not world.holds("off", [("StoveKnob",)])  # the other knob is off, but not every knob
    assert act(world, "Rotate", "plate").status == "ok"  # turning a plate round changes nothing
    assert not thing(world, "Plate").on


def test_rotating_the_faucet_fills_what_stands_in_the_sink(world):
    act(world, "Grasp", "kettle")
    act(world, "Place", "kettle", "sink")
    act(world, "Rotate", "faucet", text="Rotate the faucet to turn on the water")
    assert world.holds("filled", [("Kettle",)]) and world.holds("on", [("Faucet",)])


def test_push_and_pull_work_on_objects_not_held(world):
    assert act(world, "Pull", "fridge", text="Pull the fridge door open").status == "ok"
    assert world.holds("open", [("Fridge",)])
    assert act(world, "Push", "fridge", text="Push the fridge door closed").status == "ok"
    assert world.holds("closed", [("Fridge",)])
    act(world, "Grasp", "apple")
    held = act(world, "Push", "apple")
    assert held.status == "counterfactual" and "not held" in held.reason
    assert act(world, "Push", "light switch", text="Push the switch to turn off the light").status == "ok"
    assert world.holds("off", [("LightSwitch",)])


def test_the_words_of_a_step_can_reverse_push_and_pull(world):
    act(world, "Push", "cabinet", text="Push the cabinet door open")
    assert world.holds("open", [("Cabinet",)])
    act(world, "Pull", "cabinet", text="Pull the cabinet door closed")
    assert world.holds("closed", [("Cabinet",)])


def test_align_changes_nothing(world):
    assert act(world, "Align", "plate", "counter").status == "ok"


def test_press_switches_toggleables_as_the_words_say(world):
    cf = act(world, "Press", "plate")
    assert cf.status == "counterfactual" and "cannot be switched" in cf.reason
    act(world, "Press", "light switch", text="Press the light switch to turn on the light")
    assert world.holds("on", [("LightSwitch",)])
    act(world, "Press", "light switch", text="Press the light switch to turn on the light")
    assert world.holds("on", [("LightSwitch",)])  # "on" twice stays on
    act(world, "Press", "light switch", text="Press the light switch")
    assert world.holds("off", [("LightSwitch",)])  # no word: it flips


def test_press_picks_the_instance_the_step_would_change():
    world = World([obj("DeskLamp", "T", n=0), obj("DeskLamp", "T", n=1)], [("on", (("DeskLamp",),))])
    act(world, "Press", "desk lamp", text="Press the lamp switch to turn it off")
    assert not world.holds("off", [("DeskLamp",)])
    act(world, "Press", "desk lamp", text="Press the other lamp switch to turn it off")
    assert world.holds("off", [("DeskLamp",)])


def test_a_running_coffee_machine_fills_the_mug_in_it(world):
    act(world, "Grasp", "mug")
    act(world, "Place", "mug", "coffee machine")
    act(world, "Press", "coffee machine", text="Press the button to turn on the coffee machine")
    assert world.holds("filled", [("Mug",)]) and world.holds("placed", [("Mug",), ("CoffeeMachine",)])


def test_cutting_needs_a_held_knife(world):
    act(world, "Push", "knife", "bread", text="Push the knife down to slice the bread")
    assert not world.holds("sliced", [("Bread",)])  # the knife is still on the counter
    act(world, "Grasp", "knife")
    assert act(world, "Push", "knife", "bread", text="Push the knife down to slice the bread").status == "ok"
    assert world.holds("sliced", [("Bread",)])
    act(world, "Move", "knife", "apple", text="Move the knife to the apple and slice it")
    assert world.holds("sliced", [("Apple",)])


def test_pour_needs_the_source_held_and_a_destination_for_liquid(world):
    cf = act(world, "Pour", "wine", "mug")
    assert cf.status == "counterfactual" and "WineBottle is not held" in cf.reason
    act(world, "Grasp", "wine")
    act(world, "Grasp", "mug")
    no_liquid = act(world, "Pour", "wine", "light switch")
    assert no_liquid.status == "counterfactual" and "cannot take liquid" in no_liquid.reason
    ok = act(world, "Pour", "wine", "mug")
    assert ok.status == "ok" and ok.resolved == ["WineBottle", "Mug"]
    assert world.holds("filled", [("Mug",)])


def test_pour_with_one_target_uses_the_held_source(world):
    act(world, "Grasp", "kettle")
    assert act(world, "Pour", "pot").status == "ok"
    assert world.holds("filled", [("Pot",)])
    assert act(world, "Pour").status == "counterfactual"


def test_missing_objects_are_hallucinated_and_change_nothing(world):
    out = act(world, "Grasp", "television")
    assert out.status == "hallucinated" and out.resolved == [None] and world.hands == []


def test_unknown_action_is_counterfactual(world):
    out = world.step("Teleport", "Teleport to the fridge", [resolve("fridge")])
    assert out.status == "counterfactual" and "not an atomic action" in out.reason


def test_initial_state_and_negative_goals():
    init = [("on", (("StoveKnob",),)), ("open", (("Fridge",),)), ("placed", (("Apple",), ("Fridge",)))]
    world = World(kitchen(), init)
    assert world.holds("on", [("StoveKnob",)]) and not world.holds("off", [("StoveKnob",)])
    assert world.holds("open", [("Fridge",)]) and world.holds("placed", [("Apple",), ("Fridge",)])
    assert not world.holds("on", [("Television",)]) and not world.holds("off", [("Television",)])  # absent


def test_grasping_what_is_held_changes_nothing():
    world = World([*kitchen(), obj("Bowl", "PR", on="CounterTop|0")])
    act(world, "Grasp", "plate")
    act(world, "Grasp", "apple")
    assert act(world, "Grasp", "plate").status == "ok"  # "plate" also means Bowl, but the plate is in hand
    assert sorted(world.hands) == ["Apple|0", "Plate|0"]


# --- the reach rule (World(..., reach=True); off by default) ---------------------------------------


@pytest.fixture
def near() -> World:
    return World(kitchen(), reach=True)


def test_reach_is_off_by_default_and_in_the_planners_checker(world):
    from tapa_shared.actions import PlanChecker
    from tapa_shared.schemas import PlanStep

    assert not world.reach and act(world, "Grasp", "apple").status == "ok"  # no Move needed
    checker = PlanChecker(["Apple", "CounterTop"])
    assert not checker.world.reach
    step = PlanStep(index=1, action="Grasp", targets=["Apple"], text="Grasp the apple")
    assert checker.check(step).status == "ok"


def test_a_grasp_without_a_move_is_counterfactual_only_with_reach(world, near):
    assert act(world, "Grasp", "apple").status == "ok"
    out = act(near, "Grasp", "apple")
    assert out.status == "counterfactual" and near.hands == []
    assert out.reason == (
        "the Apple is not within reach: Move to it (or to the CounterTop it is on) first; the agent has not moved yet"
    )


def test_moving_to_the_counter_top_reaches_the_apple_on_it(near):
    assert act(near, "Move", "counter top").status == "ok"
    assert act(near, "Grasp", "apple").status == "ok"
    assert act(near, "Place", "apple", "plate").status == "ok"  # the plate is on the counter too
    assert act(near, "Grasp", "microwave").status == "counterfactual"  # reachable, but not pickupable


def test_moving_to_the_object_or_to_what_rests_on_a_receptacle_reaches_it(near):
    act(near, "Move", "apple")
    assert act(near, "Grasp", "apple").status == "ok"
    assert act(near, "Place", "apple", "counter").status == "ok"  # the counter the apple stood on
    act(near, "Move", "microwave")  # the microwave stands on the counter top
    assert act(near, "Pull", "microwave", text="Pull the microwave door open").status == "ok"
    assert act(near, "Place", "counter").status == "counterfactual"  # nothing held: the lenient reason
    act(near, "Grasp", "bread")  # on the counter, not on the microwave: out of reach
    assert near.hands == []


def test_moving_elsewhere_makes_it_unreachable_again(near):
    act(near, "Move", "counter top")
    act(near, "Move", "fridge")
    out = act(near, "Grasp", "apple")
    assert out.status == "counterfactual"
    assert out.reason == (
        "the Apple is not within reach: Move to it (or to the CounterTop it is on) first; the agent is at the Fridge"
    )
    assert act(near, "Pull", "fridge", text="Pull the fridge door open").status == "ok"
    egg = act(near, "Grasp", "egg")  # in the fridge the agent stands at
    assert egg.status == "ok" and near.holds("holding", [("Egg",)])
    cabinet = act(near, "Push", "cabinet", text="Push the cabinet door open")
    assert cabinet.status == "counterfactual" and "Cabinet is not within reach" in cabinet.reason


def test_held_objects_are_always_within_reach(near):
    act(near, "Move", "counter")
    act(near, "Grasp", "kettle")
    act(near, "Grasp", "knife")
    act(near, "Move", "light switch")
    assert act(near, "Lift", "kettle").status == "ok"
    assert act(near, "Align", "knife").status == "ok"
    assert act(near, "Rotate", "kettle").status == "ok"
    pour = act(near, "Pour", "kettle", "pot")  # the pot is on the stove: out of reach
    assert pour.status == "counterfactual" and "Pot is not within reach" in pour.reason
    act(near, "Move", "stove burner")
    assert act(near, "Pour", "kettle", "pot").status == "ok"
    assert act(near, "Release", "knife").status == "ok"


def test_the_person_is_within_reach_after_a_move_to_the_person(near):
    act(near, "Move", "counter")
    act(near, "Grasp", "apple")
    out = act(near, "Place", "apple", "person")
    assert out.status == "counterfactual" and out.reason.startswith("the person is not within reach")
    assert "the agent is at the CounterTop" in out.reason
    assert act(near, "Release", "apple", "person").status == "counterfactual"
    act(near, "Move", "person")
    assert act(near, "Place", "apple", "person").status == "ok"
    assert near.holds("delivered", [("Apple",)])
    assert act(near, "Grasp", "bread").status == "counterfactual"  # the person is not the counter


def test_a_step_the_lenient_rule_refuses_keeps_its_reason_with_reach(near):
    out = act(near, "Grasp", "fridge")
    assert out.status == "counterfactual" and "Fridge cannot be picked up" in out.reason
    held = act(near, "Place", "apple", "plate")
    assert "Apple is not held" in held.reason


def test_the_parts_of_a_fixture_are_within_reach_of_each_other(near):
    act(near, "Move", "counter")
    act(near, "Grasp", "kettle")
    act(near, "Move", "sink")
    act(near, "Place", "kettle", "sink")
    assert act(near, "Rotate", "faucet", text="Rotate the faucet to turn on the water").status == "ok"
    assert near.holds("filled", [("Kettle",)])
    act(near, "Move", "pot")  # on the stove burner: its knobs are at hand
    assert act(near, "Rotate", "stove knob", text="Turn on the burner").status == "ok"


def test_with_reach_the_instance_within_reach_is_chosen():
    scene = [*kitchen(), obj("Apple", "PS", on="Fridge|0", n=1)]
    near = World(scene, reach=True)
    act(near, "Move", "fridge")
    assert act(near, "Grasp", "apple").status == "ok" and near.hands == ["Apple|1"]
    lenient = World(scene)
    act(lenient, "Move", "fridge")
    act(lenient, "Grasp", "apple")
    assert lenient.hands == ["Apple|0"]  # the lenient judge's choice is unchanged: by id


def test_a_held_remote_reaches_the_television():
    scene = [obj("Sofa", "R"), obj("Television", "T"), obj("RemoteControl", "P", on="Sofa|0")]
    near = World(scene, reach=True)
    act(near, "Move", "sofa")
    act(near, "Grasp", "remote")
    out = act(near, "Press", "remote", "tv", text="Press the remote's power button to turn on the TV")
    assert out.status == "ok" and near.holds("on", [("Television",)])
