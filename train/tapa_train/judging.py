"""TaPA-Bench's judge applied to dataset samples (tapa_eval is a library, imported as such).

A sample's object list is a set of types, so its world has one instance per type with the
training plans' flags for that type (``scenes.type_flags``). Expert samples carry their goal;
teacher samples have none, so for them the judge checks executability only (no hallucinated
target, no counterfactual step).
"""

from __future__ import annotations

from collections.abc import Sequence

from tapa_shared.schemas import ObjectInfo

from .dataset import Sample
from .scenes import type_flags


def world_objects(types: Sequence[str]) -> list[ObjectInfo]:
    flags = type_flags()
    default = dict.fromkeys(("pickupable", "openable", "toggleable", "sliceable", "receptacle"), False)
    origin = (0.0, 0.0, 0.0)
    return [
        ObjectInfo(object_id=f"{t}|1", object_type=t, position=origin, size=origin, **flags.get(t, default))
        for t in dict.fromkeys(types)
    ]


def verdict(sample: Sample, use_text: bool = True):
    """The judge's verdict on a sample's plan (its text as a planner would have written it)."""
    from tapa_eval.judge import judge
    from tapa_eval.tasks import Task

    task = Task(id=sample.key, scene=sample.scene, instruction=sample.instruction, goal=sample.goal, init=sample.init)
    plan = sample.output if use_text else sample.steps
    return judge(task, plan, world_objects(sample.objects), room=sample.room)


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
