"""The planner's prompt: one template shared by the planner (inference) and the tuner (training).

Alpaca style, as the TaPA paper writes it (``Instruction: X_q. Input: X_l. Response: X_a``): the
instruction, then the scene's object list in natural words, then the plan in the format of
``plans.py``. A model tuned on this text must be prompted with exactly this text, so both sides
build it here; changing it means retraining, hence ``PROMPT_VERSION``.
"""

from __future__ import annotations

from collections.abc import Sequence

from .plans import natural_name

PROMPT_VERSION = 1

HEADER = (
    "Below is an instruction that describes a task for a household robot, paired with an input that lists "
    "the objects in the room. Write a step-by-step plan using only the listed objects and the actions "
    "Grasp, Release, Lift, Place, Rotate, Push, Pull, Align, Press, Pour, Move."
)


def format_objects(objects: Sequence[str]) -> str:
    """``["CounterTop", "Mug"]`` -> ``"counter top, mug"`` (order kept, duplicates dropped)."""
    return ", ".join(dict.fromkeys(natural_name(o) for o in objects))


def plan_prompt(instruction: str, objects: Sequence[str]) -> str:
    """Everything the model sees before it writes the plan; the response follows directly."""
    objects_text = format_objects(objects)
    return f"{HEADER}\n\n### Instruction:\n{instruction.strip()}\n\n### Input:\n{objects_text}\n\n### Response:\n"
