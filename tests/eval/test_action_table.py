"""One action table for the judge and the planner: they agree on every reference plan and on its breakages.

The judge runs a plan over a scene's ground-truth instances; the planner checks each decoded step
against the symbolic state of the list it was given (``PlanChecker``, one instance per type).
Both are ``tapa_shared.actions``; these tests keep them agreeing on the task files' plans.
"""

from __future__ import annotations

import msgspec
import pytest

from tapa_eval import aliases
from tapa_eval.judge import judge
from tapa_eval.tasks import load_tasks, read_references, reference_path
from tapa_shared.actions import PlanChecker, type_objects
from tapa_shared.plans import PERSON, format_plan, parse_plan
from tapatest import ROOT

TASK_FILES = sorted((ROOT / "eval" / "tasks").glob("*.jsonl"))
TASK_FILES = [p for p in TASK_FILES if not p.stem.endswith("_reference")]


def _feasible(path, truth):
    """(task, the scene's types, its reference plan as the planner writes it: every target a listed type)."""
    tasks, problems = load_tasks(path)
    assert problems == []
    plans, bad = read_references(reference_path(path).read_text())
    assert bad == []
    out = []
    for task in (t for t in tasks if not t.infeasible):
        types = sorted({o.object_type for o in truth(task.scene).objects})

        def listed(name: str, types: list[str] = types) -> str:  # "toilet lid" is the toilet
            resolution = aliases.resolve(name)
            return next((t for t in resolution.types if t in types), PERSON if resolution.person else name)

        plan = [msgspec.structs.replace(s, targets=[listed(t) for t in s.targets]) for s in plans[task.id]]
        out.append((task, types, plan))
    return out


@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_the_planner_accepts_every_step_of_every_reference_plan(path, truth):
    for task, types, plan in _feasible(path, truth):
        checker = PlanChecker(types)
        steps = parse_plan(format_plan(plan), types).steps  # as the planner reads a decoded plan
        assert len(steps) == len(plan), task.id
        for step in steps:
            outcome = checker.check(step)
            assert outcome.status == "ok", (task.id, step.index, step.action, step.targets, outcome.reason)


@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_judge_and_planner_flag_the_same_steps_of_broken_plans(path, truth):
    """Each reference plan with one step left out: on the list's world both flag as many steps.

    Not always the same ones: the judge takes a written name as every type it may fairly mean
    ("pen" may be the pencil), the planner writes listed names and reads them strictly.
    """
    compared = 0
    for task, types, plan in _feasible(path, truth):
        for drop in range(len(plan)):
            broken = [s for i, s in enumerate(plan) if i != drop]
            text = format_plan(broken)
            verdict = judge(task, text, type_objects(types), truth(task.scene).room)
            judged = sum(s.status == "counterfactual" for s in verdict.steps)
            checker = PlanChecker(types)
            checked = sum(checker.check(s).status == "counterfactual" for s in parse_plan(text, types).steps)
            assert judged == checked, (task.id, drop)
            compared += judged > 0
    assert compared >= 20, "left-out steps must break some plans, or the comparison says nothing"
