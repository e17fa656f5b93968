"""TaPA-Bench's judge applied to dataset samples (tapa_eval is a library, imported as such).

A sample's object list is a set of types, so its world has one instance per type with that
type's flags (``tapa_shared.actions.type_objects``, the world the planner checks steps in).
Expert samples carry their goal; teacher samples have none, so for them the judge checks
executability only (no hallucinated target, no counterfactual step).
"""

from __future__ import annotations

from tapa_shared.actions import type_objects

from .dataset import Sample


def verdict(sample: Sample, use_text: bool = True):
    """The judge's verdict on a sample's plan (its text as a planner would have written it)."""
    from tapa_eval.judge import judge
    from tapa_eval.tasks import Task

    task = Task(id=sample.key, scene=sample.scene, instruction=sample.instruction, goal=sample.goal, init=sample.init)
    plan = sample.output if use_text else sample.steps
    return judge(task, plan, type_objects(sample.objects), room=sample.room)


def accepts(sample: Sample) -> tuple[bool, str]:
    """(accepted, why not): executable and, where the sample has a goal, every goal condition met."""
    v = verdict(sample)
    if v.hallucinated:
        return False, f"hallucinated: {', '.join(v.hallucinated)}"
    if v.counterfactual:
        c = v.counterfactual[0]
        return False, f"counterfactual step {c.step} ({c.action}): {c.reason}"
    if not v.executable:
        return False, "no executable step"
    if not v.success:
        missing = [g.condition for g in v.goals if not g.met]
        return False, f"goal not reached: {missing}"
    return True, ""
