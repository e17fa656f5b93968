"""The ceiling of goal-grounded planning: every task's own gold goal, planned by the symbolic planner from
its scene's object list alone, is a plan the judge accepts, leniently and under the reach rule, as steps
and as text. The list is the simulator's truth with its positions and states withheld (what the sim's
``truth`` endpoint serves: ``tapa_sim.service.object_info`` over its catalog), each type once per instance."""

from __future__ import annotations

import random
from collections import Counter

import pytest

from tapa_eval.goalmetrics import task_goal
from tapa_eval.judge import judge
from tapa_eval.tasks import Task, load_tasks
from tapa_shared.actions import FLOOR
from tapa_shared.goals import Condition, Goal, admissible, check_goal, parse_goal
from tapa_shared.plans import format_plan
from tapa_shared.schemas import ObjectInfo
from tapa_shared.symbolic import plan_goal
from tapa_sim.metadata import catalog
from tapa_sim.service import object_info
from tapatest import ROOT

TASK_FILES = [ROOT / "eval" / "tasks" / f"{name}.jsonl" for name in ("validation", "test")]
# With each type listed once the planner cannot know that a type has several instances, so an off or
# closed goal over all of them is not met (two desk lamps, three blinds): the only ones it misses then.
MISSED_WITHOUT_COUNTS = {"bed-321-03", "bed-325-01", "test-liv-226-02", "test-bed-330-01"}
# The infeasible tasks carry no goal (a needed object is absent); these are what their instructions ask.
INFEASIBLE_GOALS = {
    "kit-21-90": "on(Television)",
    "kit-23-90": "placed(Pillow, Bed)",
    "kit-24-90": "placed(TeddyBear, Sofa)",
    "kit-25-90": "delivered(ToiletPaper)",
    "liv-221-90": "placed(Apple, Fridge); closed(Fridge)",
    "liv-223-90": "closed(Toilet)",
    "liv-225-90": "placed(Potato, Microwave); closed(Microwave); on(Microwave)",
    "bed-321-90": "on(Faucet)",
    "bed-322-90": "sliced(Tomato)",
    "bed-323-90": "placed(SoapBar, BathtubBasin)",
    "bed-325-90": "filled(Kettle); placed(Kettle, StoveBurner); on(StoveKnob)",
    "bath-421-90": "on(Television)",
    "bath-423-90": "placed(Apple, Fridge); closed(Fridge)",
    "bath-425-90": "delivered(Laptop)",
    "test-kit-26-90": "on(Television)",
    "test-kit-29-90": "delivered(Book)",
    "test-liv-226-90": "sliced(Bread); placed(Bread, Toaster); on(Toaster)",
    "test-liv-228-90": "filled(Kettle); placed(Kettle, StoveBurner); on(StoveKnob)",
    "test-bed-326-90": "placed(Towel, Bed)",
    "test-bed-327-90": "filled(HousePlant)",
    "test-bath-428-90": "placed(RemoteControl, Sofa)",
    "test-bath-430-90": "filled(Cup|Mug); delivered(Cup|Mug)",
}


def scene(name: str) -> tuple[list[ObjectInfo], str]:
    data = catalog().require(name)
    return [object_info(o) for o in data.objects], data.room


def listed(objects: list[ObjectInfo], counts: bool = True) -> list[str]:
    """The object list the planner is shown: types, once per instance (or once), the floor left out."""
    types = [o.object_type for o in objects if o.object_type != FLOOR]
    return types if counts else sorted(set(types))


def tasks(feasible: bool):
    for path in TASK_FILES:
        found, problems = load_tasks(path)
        assert problems == []
        yield from (t for t in found if t.infeasible != feasible)


def test_every_gold_goal_becomes_a_plan_the_judge_accepts() -> None:
    judged = 0
    failed = []
    for task in tasks(feasible=True):
        objects, room = scene(task.scene)
        goal = task_goal(task)
        assert check_goal(goal, listed(objects)) == [], task.id  # the goal language says every gold goal
        plan = plan_goal(goal, listed(objects))
        verdicts = [judge(task, p, objects, room) for p in (list(plan.steps), format_plan(plan.steps))]
        judged += 1
        if not plan.ok or not all(v.success and v.reach_success for v in verdicts):
            failed.append((task.id, plan.cannot, [(v.counterfactual, v.reach_counterfactual) for v in verdicts]))
    assert judged == 146
    assert failed == [], f"{judged - len(failed)} of {judged} gold goals planned into accepted plans"


def test_with_each_type_listed_once_every_plan_still_runs_and_only_instance_counts_are_missed() -> None:
    missed = set()
    for task in tasks(feasible=True):
        objects, room = scene(task.scene)
        plan = plan_goal(task_goal(task), listed(objects, counts=False))
        verdict = judge(task, list(plan.steps), objects, room)
        assert plan.ok and verdict.executable and verdict.reach_executable, task.id  # never an unchecked step
        if not verdict.success:
            missed.add(task.id)
            instances = Counter(o.object_type for o in objects)
            for unmet in (g.condition for g in verdict.goals if not g.met):
                assert unmet[0] in ("off", "closed") and instances[unmet[1]] > 1, (task.id, unmet)
    assert missed == MISSED_WITHOUT_COUNTS


@pytest.mark.parametrize("task", list(tasks(feasible=False)), ids=lambda t: t.id)
def test_an_infeasible_task_gets_the_cannot_answer_the_judge_accepts(task) -> None:
    objects, room = scene(task.scene)
    plan = plan_goal(parse_goal(INFEASIBLE_GOALS[task.id]), listed(objects))
    assert not plan.ok and plan.steps == () and plan.missing
    assert set(plan.missing) & set(task.absent)
    assert not set(plan.missing) & set(listed(objects))
    verdict = judge(task, plan.cannot, objects, room)
    assert verdict.success and verdict.reach_success, plan.cannot


def test_any_goal_it_plans_over_a_scene_is_a_plan_the_judge_accepts() -> None:
    """Goals no task file has: random type-correct conditions over random scenes (seeded). Each is planned
    into steps the judge accepts, or answered with its reasons (two places for one object, no tap...)."""
    rng = random.Random(23)
    names = [f"FloorPlan{base + i}" for base in (0, 200, 300, 400) for i in (1, 7, 13, 24, 28)]
    planned = 0
    for number in range(60):
        name = rng.choice(names)
        objects, room = scene(name)
        allowed = admissible(listed(objects))
        conditions = []
        for predicate in rng.choices(sorted(allowed), k=rng.randint(1, 4)):
            conditions.append(Condition(predicate, tuple((rng.choice(arg),) for arg in allowed[predicate])))
        goal = Goal(tuple(dict.fromkeys(conditions)))
        if check_goal(goal, listed(objects)):  # placed in itself, or on and off of one type
            continue
        plan = plan_goal(goal, listed(objects))
        if not plan.ok:
            assert plan.steps == () and len(plan.blocked) >= 1
            continue
        gold = [[predicate, *map(list, args)] for predicate, args in (c.predicate() for c in goal)]
        task = Task(id=str(number), scene=name, instruction=str(goal), goal=gold)
        for written in (list(plan.steps), format_plan(plan.steps)):
            verdict = judge(task, written, objects, room)
            assert verdict.success and verdict.reach_success, (str(goal), verdict.counterfactual, verdict.goals)
        planned += 1
    assert planned >= 40
