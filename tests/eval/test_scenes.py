"""The judge against real scenes (ground truth from a real ``tapa-sim serve`` over the bus):
the validation set and its reference plans, the paper's own example plans, task checks that need a scene."""

from __future__ import annotations

from tapa_eval.judge import judge
from tapa_eval.runner import prepare
from tapa_eval.tasks import Task, read_tasks
from tapa_shared.actions import World
from tapa_shared.plans import format_plan

VALIDATION_SCENES = {f"FloorPlan{base + i}" for base in (0, 200, 300, 400) for i in range(21, 26)}


def test_validation_set_covers_every_scene_and_room(validation, truth):
    tasks, plans = validation
    assert len(tasks) >= 60
    assert {t.scene for t in tasks} == VALIDATION_SCENES
    rooms = {truth(t.scene).room for t in tasks}
    assert rooms == {"Kitchen", "LivingRoom", "Bedroom", "Bathroom"}
    assert set(plans) == {t.id for t in tasks}
    lengths = sorted(len(p) for p in plans.values() if not isinstance(p, str))
    assert lengths[0] <= 2 and lengths[-1] >= 10  # from "turn off the light" to "make a sandwich"


def test_every_reference_plan_succeeds_as_steps_and_as_text_lenient_and_with_reach(validation, truth):
    tasks, plans = validation
    for t in tasks:
        scene = truth(t.scene)
        world = World(scene.objects, t.init_predicates())
        if t.infeasible:  # its reference is the "cannot" answer naming what is absent
            assert judge(t, plans[t.id], scene.objects, scene.room).success, t.id
            continue
        assert not all(world.holds(n, a) for _, (n, a) in t.goal_items()), f"{t.id}: goal met before any step"
        for plan in (plans[t.id], format_plan(plans[t.id])):
            verdict = judge(t, plan, scene.objects, scene.room)
            assert verdict.success, (t.id, verdict.counterfactual, verdict.hallucinated, verdict.goals)
            assert verdict.reach_success, (t.id, verdict.reach_counterfactual)  # every reference plan navigates


def test_validation_tasks_pass_the_scene_checks(validation, sim):
    tasks, _ = validation
    ready, problems = prepare(tasks, sim)
    assert problems == [] and len(ready) == len(tasks)


def test_scene_checks_report_line_numbers(sim):
    text = "\n".join(
        [
            '{"id": "ok", "scene": "FloorPlan21", "instruction": "x", "goal": [["on", "CoffeeMachine"]]}',
            '{"id": "nowhere", "scene": "FloorPlan999", "instruction": "x", "goal": [["on", "Television"]]}',
            '{"id": "no-tv", "scene": "FloorPlan21", "instruction": "x", "goal": [["on", "Television"]]}',
            '{"id": "none-of", "scene": "FloorPlan21", "instruction": "x",'
            ' "goal": [["placed", ["Vase", "Statue"], "Chair"]]}',
            '{"id": "no-init", "scene": "FloorPlan21", "instruction": "x", "goal": [["off", "LightSwitch"]],'
            ' "init": [["on", "FloorLamp"]]}',
            '{"id": "trivial", "scene": "FloorPlan21", "instruction": "x", "goal": [["off", "LightSwitch"]]}',
        ]
    )
    tasks, problems = read_tasks(text)
    assert problems == []
    ready, problems = prepare(tasks, sim)
    assert [t.id for t, _ in ready] == ["ok", "trivial"]
    found = {(p.line, p.fatal): p.message for p in problems}
    assert "unknown scene 'FloorPlan999'" in found[(2, True)]
    assert "Television does not exist in FloorPlan21" in found[(3, True)]
    assert "Vase or Statue does not exist" in found[(4, True)]
    assert "init type FloorLamp does not exist" in found[(5, True)]
    assert "already holds" in found[(6, False)]


def _task(scene: str, goal) -> Task:
    return Task(id="paper", scene=scene, instruction="-", goal=goal)


TV_PLAN = """Step 1. Move closer to the television set
Step 2. Grasp the TV remote control
Step 3. Turn on the TV using the remote control (Press)
Done"""

WINE_PLAN = """Step 1. Grasp a bottle of wine (Target: wine)
Step 2. Grasp a glass (Target: glass)
Step 3. Pour the wine into the glass (Target: wine, glass)
Step 4. Place the bottle of wine on the table (Target: wine, table)
Step 5. Move to the person and hand over the glass (Target: person)
Done"""

SANDWICH_PLAN = """Step 1. Grasp a knife (Target: knife)
Step 2. Move to the bread (Target: bread)
Step 3. Push the knife down to slice the bread (Target: knife, bread)
Step 4. Move the knife to the lettuce and slice it (Target: knife, lettuce)
Step 5. Place the knife on the counter top (Target: knife, counter top)
Step 6. Grasp a slice of bread (Target: bread)
Step 7. Grasp the sliced lettuce (Target: lettuce)
Step 8. Move to the plate (Target: plate)
Step 9. Place the bread on the plate (Target: bread, plate)
Step 10. Place the lettuce on the plate, on top of the bread (Target: lettuce, plate)
Done"""

SANDWICH_GOAL = [
    ["sliced", "Bread"],
    ["sliced", "Lettuce"],
    ["placed", "Bread", "Plate"],
    ["placed", "Lettuce", "Plate"],
]


def test_paper_tv_plan_in_a_living_room(truth):
    scene = truth("FloorPlan221")
    verdict = judge(_task("FloorPlan221", [["on", "Television"]]), TV_PLAN, scene.objects, scene.room)
    assert verdict.success, verdict
    assert [s.action for s in verdict.steps] == ["Move", "Grasp", "Press"]
    assert set(verdict.steps[2].resolved) == {"Television", "RemoteControl"}


def test_paper_tv_plan_in_a_kitchen_hallucinates_the_tv(truth):
    scene = truth("FloorPlan21")
    verdict = judge(_task("FloorPlan21", [["on", "CoffeeMachine"]]), TV_PLAN, scene.objects, scene.room)
    assert not verdict.executable and "television set" in verdict.hallucinated


def test_paper_wine_plan(truth):
    scene = truth("FloorPlan23")  # the validation kitchen with a wine bottle
    goal = [["filled", ["Cup", "Mug"]], ["delivered", ["Cup", "Mug"]]]
    verdict = judge(_task("FloorPlan23", goal), WINE_PLAN, scene.objects, scene.room)
    assert verdict.success, verdict
    assert verdict.steps[2].resolved == ["WineBottle", "Cup"]
    other = truth("FloorPlan21")  # no wine there: the same plan hallucinates it
    assert "wine" in judge(_task("FloorPlan21", goal), WINE_PLAN, other.objects, other.room).hallucinated


def test_paper_sandwich_plan(truth):
    scene = truth("FloorPlan21")
    verdict = judge(_task("FloorPlan21", SANDWICH_GOAL), SANDWICH_PLAN, scene.objects, scene.room)
    assert verdict.success, verdict
    assert verdict.plan_length == 10


def test_sandwich_with_three_hands_is_counterfactual(truth):
    plan = """Step 1. Grasp a plate (Target: plate)
Step 2. Grasp a knife (Target: knife)
Step 3. Grasp a piece of bread (Target: bread)
Step 4. Move the knife to the bread and slice it (Target: knife, bread)
Done"""
    scene = truth("FloorPlan21")
    verdict = judge(_task("FloorPlan21", SANDWICH_GOAL), plan, scene.objects, scene.room)
    assert not verdict.executable and not verdict.success
    assert verdict.counterfactual[0].step == 3 and "both hands are full" in verdict.counterfactual[0].reason
