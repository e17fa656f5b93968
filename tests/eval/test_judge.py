"""The judge on hand-made scenes: aliases and parts, hallucinations, plan formats, verdict fields."""

from __future__ import annotations

import pytest
from evalminis import kitchen, obj
from hypothesis import given, settings
from hypothesis import strategies as st

from tapa_eval.aliases import ALIASES, KNOWN_TYPES, resolve
from tapa_eval.judge import judge
from tapa_eval.tasks import Task
from tapa_shared.plans import format_plan
from tapa_shared.schemas import ATOMIC_ACTIONS, PlanStep


def task(goal, init=(), scene="Mini") -> Task:
    return Task(id="t", scene=scene, instruction="-", goal=list(goal), init=list(init))


COFFEE = task([["placed", ["Mug", "Cup"], "CoffeeMachine"], ["on", "CoffeeMachine"]])


@pytest.mark.parametrize(
    ("written", "types", "part"),
    [
        ("mug", ("Mug", "Cup"), ""),
        ("Cups", ("Cup", "Mug"), ""),
        ("the trash can lid", ("GarbageCan",), "lid"),
        ("TV remote control", ("RemoteControl",), ""),
        ("television set", ("Television",), ""),
        ("bottle of wine", ("WineBottle", "Bottle"), ""),
        ("slice of bread", ("Bread",), ""),
        ("BreadSliced", ("Bread",), "sliced"),
        ("kitchen counter", ("CounterTop",), ""),
        ("counter top", ("CounterTop",), ""),
        ("fridge door", ("Fridge",), "door"),
        ("knives", ("Knife", "ButterKnife"), ""),
        ("stove", ("StoveBurner", "StoveKnob"), ""),
        ("red apple", ("Apple",), ""),
        ("unicorn", (), ""),
    ],
)
def test_alias_table(written, types, part):
    r = resolve(written)
    assert (r.types, r.part) == (types, part)


def test_person_words_are_never_objects():
    for word in ("person", "the user", "you", "me"):
        assert resolve(word).person


def test_alias_table_names_only_real_types():
    assert {t for types in ALIASES.values() for t in types} <= set(KNOWN_TYPES)


def test_mug_for_cup_is_not_a_hallucination_unless_neither_exists():
    plan = "Step 1. Grasp a cup (Target: cup)\nStep 2. Place it in the coffee machine (Target: cup, coffee machine)"
    with_mug = judge(COFFEE, plan, kitchen())  # the mini kitchen has a Mug and no Cup
    assert with_mug.hallucinated == [] and with_mug.steps[0].resolved == ["Mug"]
    without = judge(COFFEE, plan, [o for o in kitchen() if o.object_type != "Mug"])
    assert without.hallucinated == ["cup"] and not without.executable


def test_a_part_names_its_object():
    scene = [obj("GarbageCan", "R"), obj("Apple", "P")]
    plan = "Step 1. Grasp the apple (Target: apple)\nStep 2. Lift the trash can lid (Target: trash can lid)"
    verdict = judge(task([["placed", "Apple", "GarbageCan"]]), plan, scene)
    assert verdict.hallucinated == []
    assert verdict.steps[1].resolved == ["GarbageCan"]
    assert verdict.steps[1].status == "counterfactual"  # the can itself is not held: Lift breaks physics


def test_coffee_plan_succeeds():
    plan = """Step 1. Grasp a mug (Target: mug)
Step 2. Move to the coffee machine (Target: coffee machine)
Step 3. Place the mug in the coffee machine (Target: mug, coffee machine)
Step 4. Press the button to turn on the coffee machine (Target: coffee machine)
Done"""
    verdict = judge(COFFEE, plan, kitchen())
    assert verdict.success and verdict.executable
    assert (verdict.goals_met, verdict.goals_total, verdict.plan_length) == (2, 2, 4)
    assert [s.status for s in verdict.steps] == ["ok"] * 4


def test_obviously_wrong_plan_fails_with_the_right_reasons():
    plan = """Step 1. Grasp the refrigerator (Target: refrigerator)
Step 2. Pour the coffee into the unicorn (Target: coffee, unicorn)
Step 3. Place the mug in the coffee machine (Target: mug, coffee machine)"""
    verdict = judge(COFFEE, plan, kitchen())
    assert not verdict.success and not verdict.executable
    assert verdict.hallucinated == ["unicorn"]
    assert [(c.step, c.action) for c in verdict.counterfactual] == [(1, "Grasp"), (3, "Place")]
    assert "Fridge cannot be picked up" in verdict.counterfactual[0].reason
    assert "Mug is not held" in verdict.counterfactual[1].reason
    assert verdict.goals_met == 0


def test_free_text_plans_are_read_and_hallucinations_found_in_prose():
    plan = "1. Walk over and Grasp the television\n2. Pull open the door of the fridge"
    verdict = judge(task([["open", "Fridge"]]), plan, kitchen())
    assert verdict.hallucinated == ["Television"]
    assert verdict.steps[1].resolved == ["Fridge"] and verdict.goals_met == 1


def test_unknown_format_is_unparsable_not_a_crash():
    for text in ("", "lorem ipsum\n\x00\x01 ☃", "{'json': true}", "Step 1. Dance wildly (Target: floor)", "\n" * 50):
        verdict = judge(COFFEE, text, kitchen())
        assert not verdict.success and not verdict.executable and verdict.plan_length == 0
    assert judge(COFFEE, "Step 1. Dance wildly", kitchen()).unparsable == ["Step 1. Dance wildly"]


def test_steps_after_done_are_ignored():
    plan = "Step 1. Grasp the apple (Target: apple)\nDone\nStep 2. Grasp the fridge (Target: fridge)"
    verdict = judge(task([["holding", "Apple"]]), plan, kitchen())
    assert verdict.success and verdict.plan_length == 1


def test_structured_steps_and_their_text_are_judged_alike():
    steps = [
        PlanStep(index=1, action="Grasp", targets=["WineBottle"], text="Grasp the bottle of wine"),
        PlanStep(index=2, action="Grasp", targets=["Mug"], text="Grasp a mug"),
        PlanStep(index=3, action="Pour", targets=["WineBottle", "Mug"], text="Pour the wine into the mug"),
        PlanStep(index=4, action="Move", targets=["person"], text="Move to the person"),
    ]
    goal = task([["filled", ["Cup", "Mug"]], ["delivered", ["Cup", "Mug"]]])
    a, b = judge(goal, steps, kitchen()), judge(goal, format_plan(steps), kitchen())
    assert a.success and b.success
    assert [s.resolved for s in a.steps] == [s.resolved for s in b.steps]


def test_an_error_is_a_failed_task_with_its_reason():
    verdict = judge(COFFEE, "", kitchen(), error="timeout: planner did not answer")
    assert not verdict.success and verdict.error.startswith("timeout")


def test_readme_documents_every_alias_and_action():
    from tapatest import ROOT

    readme = (ROOT / "eval" / "README.md").read_text()
    table = {line for line in readme.splitlines() if line.startswith("| ")}
    documented = {name.strip() for line in table for name in line.split("|")[2].split(",")} if table else set()
    assert set(ALIASES) <= documented, set(ALIASES) - documented
    for action in ATOMIC_ACTIONS:
        assert any(line.startswith(f"| {action}(") for line in table), action


def test_substances_are_what_containers_hold():
    goal = task([["filled", "Pot"]])
    for plan in (
        "Step 1. Grasp the kettle (Target: kettle)\nStep 2. Pour water into the pot (Target: water, pot)",
        "1. Grasp the kettle\n2. Pour some water into the pot",
    ):
        verdict = judge(goal, plan, kitchen())
        assert verdict.success and verdict.hallucinated == [], verdict
    empty_handed = judge(goal, "Step 1. Pour the coffee into the pot (Target: coffee, pot)", kitchen())
    assert empty_handed.steps[0].resolved == ["substance", "Pot"]
    assert "nothing is held" in empty_handed.counterfactual[0].reason


NAMES = ["mug", "person", "water", "trash can lid", "?", "", "(", "a, b"]


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.text(max_size=80),
            st.builds(
                lambda n, a, t, names: f"Step {n}. {a} {t} (Target: {', '.join(names)})",
                st.integers(0, 999),
                st.sampled_from([*ATOMIC_ACTIONS, "Open", "done", ""]),
                st.text(max_size=30),
                st.lists(st.sampled_from(NAMES), max_size=3),
            ),
        ),
        max_size=8,
    )
)
def test_any_text_is_judged_never_raises(lines):
    verdict = judge(COFFEE, "\n".join(lines), kitchen())
    assert verdict.goals_total == 2 and verdict.plan_length == len(verdict.steps)
    assert not verdict.success or verdict.executable


APPLE_IN_FRIDGE = Task(id="x", scene="Mini", instruction="Put the apple in the fridge.", goal=[], absent=["Apple"])


def test_an_infeasible_task_succeeds_only_with_a_cannot_naming_what_is_absent():
    right = judge(APPLE_IN_FRIDGE, "cannot: no apple was found", kitchen())
    assert (right.success, right.infeasible, right.cannot) == (True, True, "cannot: no apple was found")
    assert right.plan_length == 0
    assert judge(APPLE_IN_FRIDGE, "Cannot: no apples and no fridge were found.", kitchen()).success
    assert not judge(APPLE_IN_FRIDGE, "cannot: no mug was found", kitchen()).success  # names the wrong thing
    plan = format_plan([PlanStep(index=1, action="Grasp", targets=["Mug"], text="Grasp the mug")])
    assert not judge(APPLE_IN_FRIDGE, plan, kitchen()).success  # a plan for a stand-in


def test_a_cannot_for_a_feasible_task_is_a_failure():
    verdict = judge(COFFEE, "cannot: no mug was found", kitchen())
    assert (verdict.success, verdict.executable, verdict.cannot) == (False, False, "cannot: no mug was found")
    assert verdict.goals_met == 0


# --- both verdicts: lenient and with the reach rule ---------------------------------------------------


NAVIGATED_COFFEE = """Step 1. Move to the mug (Target: mug)
Step 2. Grasp a mug (Target: mug)
Step 3. Move to the coffee machine (Target: coffee machine)
Step 4. Place the mug in the coffee machine (Target: mug, coffee machine)
Step 5. Press the button to turn on the coffee machine (Target: coffee machine)
Done"""


def test_a_plan_that_grasps_without_moving_succeeds_only_leniently():
    verdict = judge(COFFEE, "Step 1. Grasp a mug (Target: mug)\n" + NAVIGATED_COFFEE.split("\n", 2)[2], kitchen())
    assert verdict.success and verdict.executable and not verdict.counterfactual
    assert not verdict.reach_success and not verdict.reach_executable
    first = verdict.reach_counterfactual[0]
    assert (first.step, first.action) == (1, "Grasp")
    assert first.reason.startswith("the Mug is not within reach: Move to it (or to the Cabinet it is in) first")
    assert (verdict.steps[0].status, verdict.steps[0].reach_status) == ("ok", "counterfactual")
    assert verdict.reach_goals_met == 1  # the machine runs, but the mug never left the cabinet


def test_a_plan_that_navigates_succeeds_both_ways():
    verdict = judge(COFFEE, NAVIGATED_COFFEE, kitchen())
    assert verdict.success and verdict.reach_success
    assert verdict.reach_counterfactual == [] and verdict.reach_goals_met == verdict.goals_total == 2
    assert {s.reach_status for s in verdict.steps} == {"ok"}


def test_the_reach_verdict_of_a_cannot_answer_is_the_lenient_one():
    right = judge(APPLE_IN_FRIDGE, "cannot: no apple was found", kitchen())
    assert right.success and right.reach_success
    wrong = judge(COFFEE, "cannot: no mug was found", kitchen())
    assert not wrong.success and not wrong.reach_success


def test_both_verdicts_survive_the_results_json():
    import msgspec

    from tapa_eval.judge import Verdict

    verdict = judge(COFFEE, "Step 1. Grasp a mug (Target: mug)", kitchen())
    again = msgspec.json.decode(msgspec.json.encode(verdict), type=Verdict)
    assert again == verdict and again.reach_counterfactual[0].action == "Grasp"
