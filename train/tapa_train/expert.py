"""The expert generator: (instruction, plan) samples for an object list without any LLM.

For each object list it finds the families whose required roles can all be bound to listed
objects, draws a few of them, binds roles (seeded), picks a phrasing and writes the plan. The
result is only a candidate: ``filters.run`` keeps it only if the judge accepts it.
"""

from __future__ import annotations

import random
import string
from collections.abc import Iterable, Iterator

from tapa_shared.plans import format_plan, natural_name
from tapa_shared.prompts import format_objects
from tapa_shared.schemas import PlanStep

from .augment import ObjectList
from .dataset import Sample
from .families import FAMILIES, Family, PlanBuilder


def bind(fam: Family, objects: Iterable[str], rng: random.Random) -> dict[str, str] | None:
    """Role -> object type for this list, or None when a required role has no object."""
    present = set(objects)
    used: set[str] = set()
    binding: dict[str, str] = {}
    for roles, required in ((fam.roles, True), (fam.optional, False)):
        for role, types in roles.items():
            choices = [t for t in types if t in present and t not in used]
            if not choices:
                if required:
                    return None
                continue
            binding[role] = rng.choice(choices)
            used.add(binding[role])
    return binding


def placeholders(text: str) -> set[str]:
    return {field for _, field, _, _ in string.Formatter().parse(text) if field}


def instruction(fam: Family, binding: dict[str, str], rng: random.Random) -> str:
    template = rng.choice(fam.phrasings)
    return template.format(**{r: natural_name(t) for r, t in binding.items()})


def plan_steps(fam: Family, binding: dict[str, str], rng: random.Random) -> list[PlanStep]:
    builder = PlanBuilder(binding, rng)
    fam.build(builder)
    return [PlanStep(index=i, action=s.action, targets=s.targets, text=s.text) for i, s in enumerate(builder.steps, 1)]


def sample_for(fam: Family, lst: ObjectList, seed: int) -> Sample | None:
    rng = random.Random(f"{seed}:{lst.key}:{fam.name}")
    binding = bind(fam, lst.objects, rng)
    if binding is None:
        return None
    steps = plan_steps(fam, binding, rng)
    return Sample(
        key=f"{lst.key}/{fam.name}",
        instruction=instruction(fam, binding, rng),
        input=format_objects(lst.objects),
        output=format_plan(steps),
        scene=lst.scene,
        room=lst.room,
        source="expert",
        family=fam.name,
        objects=list(lst.objects),
        steps=steps,
    )


def eligible(lst: ObjectList) -> list[Family]:
    present = set(lst.objects)
    return [
        f
        for f in FAMILIES
        if lst.room in f.rooms and all(any(t in present for t in types) for types in f.roles.values())
    ]


def generate(lists: Iterable[ObjectList], per_list: int = 3, seed: int = 0) -> Iterator[Sample]:
    """Up to ``per_list`` candidate samples per object list, each from a different family."""
    for lst in lists:
        rng = random.Random(f"{seed}:{lst.key}")
        # weighted draw without replacement (Efraimidis-Spirakis keys): rare, richer tasks win
        families = sorted(eligible(lst), key=lambda f: rng.random() ** (1.0 / f.weight), reverse=True)
        made = 0
        for fam in families:
            if made == per_list:
                break
            sample = sample_for(fam, lst, seed)
            if sample is not None:
                made += 1
                yield sample
