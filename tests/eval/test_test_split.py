"""The test split (``eval/tasks/test.jsonl``) against real scenes: only the held-out test floor plans
x26-x30, every room type about equally, a third compound, indirect requests, and every reference plan
accepted by the judge against the simulator's ground truth. The split is never used for training or
for choosing a recipe; ``tests/train/test_augment.py`` checks that no training sample comes from it."""

from __future__ import annotations

import re
import subprocess
from collections import Counter

from tapa_eval.judge import judge
from tapa_eval.runner import prepare
from tapa_eval.tasks import World
from tapa_shared.ithor import split_of
from tapa_shared.plans import format_plan
from tapatest import ROOT, VENV_BIN, bus_env

TEST = ROOT / "eval" / "tasks" / "test.jsonl"
TEST_SCENES = {f"FloorPlan{base + i}" for base in (0, 200, 300, 400) for i in range(26, 31)}
TAGS = {"compound", "indirect"}


def _words(text: str) -> str:
    return re.sub(r"[^a-z ]+", "", text.lower()).strip()


def test_test_split_is_on_the_test_scenes_only_and_balanced(test_split, validation, truth):
    tasks, plans = test_split
    feasible = [t for t in tasks if not t.infeasible]
    assert len(feasible) >= 64
    assert {split_of(t.scene) for t in tasks} == {"test"}
    assert {t.scene for t in feasible} == TEST_SCENES
    per_room = Counter(truth(t.scene).room for t in feasible)
    assert set(per_room) == {"Kitchen", "LivingRoom", "Bedroom", "Bathroom"}
    assert min(per_room.values()) >= 14 and max(per_room.values()) - min(per_room.values()) <= 4, per_room
    assert set(plans) == {t.id for t in tasks}
    infeasible = [t for t in tasks if t.infeasible]
    assert infeasible and len(infeasible) < len(feasible) / 4  # a few, most tasks are feasible
    # written apart from validation: no instruction is one of validation's
    assert not {_words(t.instruction) for t in tasks} & {_words(t.instruction) for t in validation[0]}
    assert len({_words(t.instruction) for t in tasks}) == len(tasks)


def test_test_split_tags_compound_and_indirect_requests(test_split):
    tasks, _ = test_split
    feasible = [t for t in tasks if not t.infeasible]
    assert {tag for t in tasks for tag in t.tags} <= TAGS
    compound = [t for t in feasible if "compound" in t.tags]
    indirect = [t for t in feasible if "indirect" in t.tags]
    assert len(compound) * 3 >= len(feasible), len(compound)
    assert len(indirect) >= 10, len(indirect)
    assert all(len(t.goal) >= 2 for t in compound)  # two or three sub-goals: at least two conditions
    for tag in TAGS:  # in every room type
        assert len({t.id.split("-")[1] for t in feasible if tag in t.tags}) == 4, tag


def test_every_test_reference_plan_succeeds_as_steps_and_as_text_lenient_and_with_reach(test_split, truth):
    tasks, plans = test_split
    for t in tasks:
        scene = truth(t.scene)
        if t.infeasible:  # the reference is the "cannot" answer naming what is absent
            assert judge(t, plans[t.id], scene.objects, scene.room).success, t.id
            continue
        world = World(scene.objects, t.init_predicates())
        assert not all(world.holds(n, a) for _, (n, a) in t.goal_items()), f"{t.id}: goal met before any step"
        for plan in (plans[t.id], format_plan(plans[t.id])):
            verdict = judge(t, plan, scene.objects, scene.room)
            assert verdict.success, (t.id, verdict.counterfactual, verdict.hallucinated, verdict.goals)
            assert not verdict.counterfactual and not verdict.hallucinated and not verdict.unparsable
            assert verdict.reach_success and not verdict.reach_counterfactual, (t.id, verdict.reach_counterfactual)


def test_test_tasks_pass_the_scene_checks(test_split, sim):
    tasks, _ = test_split
    ready, problems = prepare(tasks, sim)
    assert problems == [] and len(ready) == len(tasks)


def test_check_accepts_the_test_split(sim, router_endpoint):
    out = subprocess.run(
        [str(VENV_BIN / "tapa-eval"), "check", "--tasks", str(TEST), "--strict"],
        env=bus_env(router_endpoint),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "reference plans succeed" in out.stdout
