"""Goal interpretation: how well a predicted goal matches a task's, as precision, recall and F1.

A predicted condition is right when the task accepts it: the same predicate and, argument by
argument, only types the task's argument allows, read as the executor reads them
(``goals.Condition.predicate``): the task's ``["filled", ["Cup", "Mug"]]`` accepts
``filled(Mug)``, and a receptacle stands for every part of its fixture (``placed(Apple, Sink)``
meets ``["placed", "Apple", "SinkBasin"]``). A condition written twice counts once.

Each measure has one job, like habitat-lab's measures: ``update(predicted, gold)`` scores one task
and keeps the score, ``value`` is the mean over the tasks scored so far (a macro average, None
before the first), ``reset()`` forgets them.

- ``GoalPrecision``: the share of predicted conditions the task accepts (an empty prediction: 1.0
  for an empty task goal, else 0.0);
- ``GoalRecall``: the share of the task's conditions some predicted condition meets (1.0 for an
  empty task goal);
- ``GoalF1``: the harmonic mean of the two for the task (0.0 when both are 0).
"""

from __future__ import annotations

from tapa_shared.goals import Condition, Goal

from .tasks import Task


def task_goal(task: Task) -> Goal:
    """A task's goal conditions as a ``Goal`` (alternatives kept)."""
    return Goal.from_predicates(predicate for _, predicate in task.goal_items())


def accepts(gold: Condition, predicted: Condition) -> bool:
    """Whether the task's ``gold`` condition is met by the ``predicted`` one."""
    name, gold_args = gold.predicate()
    predicted_name, predicted_args = predicted.predicate()
    if predicted_name != name or len(predicted_args) != len(gold_args):
        return False
    return all(set(p) <= set(g) for p, g in zip(predicted_args, gold_args, strict=True))


def precision(predicted: Goal, gold: Goal) -> float:
    if not predicted.conditions:
        return 1.0 if not gold.conditions else 0.0
    right = sum(any(accepts(g, p) for g in gold.conditions) for p in predicted.conditions)
    return right / len(predicted.conditions)


def recall(predicted: Goal, gold: Goal) -> float:
    if not gold.conditions:
        return 1.0
    met = sum(any(accepts(g, p) for p in predicted.conditions) for g in gold.conditions)
    return met / len(gold.conditions)


def f1(predicted: Goal, gold: Goal) -> float:
    p, r = precision(predicted, gold), recall(predicted, gold)
    return 2 * p * r / (p + r) if p + r else 0.0


class GoalMeasure:
    """One score per task; ``value`` is their mean. Subclasses say how a task is scored."""

    name = ""

    def __init__(self) -> None:
        self.scores: list[float] = []

    def score(self, predicted: Goal, gold: Goal) -> float:
        raise NotImplementedError

    def update(self, predicted: Goal, gold: Goal) -> float:
        """Score one task, keep the score, and return it."""
        value = self.score(predicted, gold)
        self.scores.append(value)
        return value

    def reset(self) -> None:
        self.scores.clear()

    @property
    def value(self) -> float | None:
        return sum(self.scores) / len(self.scores) if self.scores else None


class GoalPrecision(GoalMeasure):
    name = "goal_precision"

    def score(self, predicted: Goal, gold: Goal) -> float:
        return precision(predicted, gold)


class GoalRecall(GoalMeasure):
    name = "goal_recall"

    def score(self, predicted: Goal, gold: Goal) -> float:
        return recall(predicted, gold)


class GoalF1(GoalMeasure):
    name = "goal_f1"

    def score(self, predicted: Goal, gold: Goal) -> float:
        return f1(predicted, gold)
