"""Goal interpretation metrics: a predicted goal against a task's, condition by condition."""

from __future__ import annotations

import pytest

from tapa_eval.goalmetrics import GoalF1, GoalPrecision, GoalRecall, accepts, f1, precision, recall, task_goal
from tapa_eval.tasks import read_tasks
from tapa_shared.goals import Goal, parse_goal

COFFEE = (
    '{"id": "c", "scene": "FloorPlan21", "instruction": "Pour me a glass of wine and put the apple in the sink.",'
    ' "goal": [["filled", ["Cup", "Mug"]], ["delivered", ["Cup", "Mug"]], ["placed", "Apple", ["SinkBasin", "Sink"]],'
    ' ["closed", "Fridge"]]}'
)


@pytest.fixture
def gold() -> Goal:
    tasks, problems = read_tasks(COFFEE)
    assert problems == []
    return task_goal(tasks[0])


@pytest.mark.parametrize(
    ("predicted", "accepted"),
    [
        ("filled(Mug)", True),  # one of the task's alternatives
        ("filled(Cup|Mug)", True),
        ("filled(Mug|Bowl)", False),  # a bowl the task does not accept
        ("delivered(Cup)", True),
        ("placed(Apple, Sink)", True),
        ("placed(Apple, SinkBasin)", True),
        ("placed(Apple, CounterTop)", False),
        ("closed(Fridge)", True),
        ("open(Fridge)", False),
        ("on(Faucet)", False),
    ],
)
def test_a_predicted_condition_counts_when_the_task_accepts_it(gold: Goal, predicted: str, accepted: bool) -> None:
    [condition] = parse_goal(predicted).conditions
    assert any(accepts(g, condition) for g in gold) is accepted


def test_a_receptacle_means_its_whole_fixture() -> None:
    [gold] = parse_goal("placed(SoapBar, BathtubBasin)").conditions
    [predicted] = parse_goal("placed(SoapBar, Bathtub)").conditions
    assert accepts(gold, predicted)


def test_precision_recall_and_f1_of_one_task(gold: Goal) -> None:
    predicted = parse_goal("filled(Mug); delivered(Mug); on(Faucet)")
    assert precision(predicted, gold) == pytest.approx(2 / 3)
    assert recall(predicted, gold) == pytest.approx(2 / 4)
    assert f1(predicted, gold) == pytest.approx(2 * (2 / 3) * (1 / 2) / (2 / 3 + 1 / 2))
    exact = parse_goal("filled(Cup); delivered(Cup); placed(Apple, Sink); closed(Fridge)")
    assert (precision(exact, gold), recall(exact, gold), f1(exact, gold)) == (1.0, 1.0, 1.0)
    wrong = parse_goal("on(Television)")
    assert (precision(wrong, gold), recall(wrong, gold), f1(wrong, gold)) == (0.0, 0.0, 0.0)


def test_empty_goals() -> None:
    nothing, something = Goal(()), parse_goal("on(Television)")
    assert (precision(nothing, nothing), recall(nothing, nothing)) == (1.0, 1.0)
    assert (precision(nothing, something), recall(nothing, something), f1(nothing, something)) == (0.0, 0.0, 0.0)
    assert (precision(something, nothing), recall(something, nothing)) == (0.0, 1.0)


def test_each_measure_averages_its_own_score_over_the_tasks(gold: Goal) -> None:
    measures = [GoalPrecision(), GoalRecall(), GoalF1()]
    assert [m.value for m in measures] == [None, None, None]
    assert [m.name for m in measures] == ["goal_precision", "goal_recall", "goal_f1"]
    for predicted in ("filled(Mug); delivered(Mug)", "on(Faucet)"):
        for m in measures:
            m.update(parse_goal(predicted), gold)
    assert measures[0].value == pytest.approx((1.0 + 0.0) / 2)
    assert measures[1].value == pytest.approx((0.5 + 0.0) / 2)
    assert measures[2].value == pytest.approx((2 * 0.5 / 1.5 + 0.0) / 2)
    for m in measures:
        m.reset()
    assert [m.value for m in measures] == [None, None, None]
