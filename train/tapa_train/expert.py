"""The expert generator: (instruction, plan, goal) samples for an object list without any LLM.

For each object list it finds the families whose required roles can all be bound to listed
objects, draws a few of them (weighted, seeded), binds roles, picks a phrasing and writes the
plan and the goal it reaches; now and then it chains two simple families into one compound
instruction ("Turn on the TV and bring me the phone."). Instructions sometimes name objects the
way people do ("phone", "trash can": TaPA-Bench's alias table) while plans always use the
listed names. Each sample is only a candidate: ``filters.run`` keeps it if the judge accepts it.
"""

from __future__ import annotations

import functools
import random
import string
from collections.abc import Iterable, Iterator

from tapa_shared.plans import format_plan, natural_name, render_objects
from tapa_shared.schemas import PlanStep

from .augment import ObjectList
from .dataset import Sample
from .families import FAMILIES, Family, PlanBuilder

COMPOUND_SHARE = 0.2
JOINERS = (" and ", ", then ", " and then ")


@functools.cache
def colloquial() -> dict[str, tuple[str, ...]]:
    """Type -> everyday names that TaPA-Bench's alias table resolves to that type first."""
    from tapa_eval.aliases import ALIASES

    out: dict[str, list[str]] = {}
    for phrase, types in ALIASES.items():
        if types and phrase != natural_name(types[0]) and len(phrase.split()) <= 2:
            out.setdefault(types[0], []).append(phrase)
    return {t: tuple(v) for t, v in out.items()}


def bind(
    fam: Family, objects: Iterable[str], rng: random.Random, used: set[str] | None = None
) -> dict[str, str] | None:
    """Role -> object type for this list (objects in ``used`` excluded and then added), or None when
    a required role has no object or a few draws find no binding that ``fam.fits``."""
    present = set(objects)
    used = set() if used is None else used
    for _ in range(4):
        taken = set(used)
        binding: dict[str, str] = {}
        for roles, required in ((fam.roles, True), (fam.optional, False)):
            for role, types in roles.items():
                choices = [t for t in types if t in present and t not in taken]
                if not choices:
                    if required:
                        return None
                    continue
                binding[role] = rng.choice(choices)
                taken.add(binding[role])
        if fam.fits is None or fam.fits(binding):
            used |= set(binding.values())
            return binding
    return None


def placeholders(text: str) -> set[str]:
    return {field for _, field, _, _ in string.Formatter().parse(text) if field}


def spoken(binding: dict[str, str], rng: random.Random) -> dict[str, str]:
    """How the instruction names each bound object: its natural name, or now and then an alias."""
    names = {}
    for role, typ in binding.items():
        aliases = colloquial().get(typ, ())
        names[role] = rng.choice(aliases) if aliases and rng.random() < 0.3 else natural_name(typ)
    return names


def build(fam: Family, binding: dict[str, str], rng: random.Random) -> PlanBuilder:
    builder = PlanBuilder(binding, rng)
    fam.build(builder)
    return builder


def to_steps(builders: list[PlanBuilder]) -> list[PlanStep]:
    steps = [s for b in builders for s in b.steps]
    return [PlanStep(index=i, action=s.action, targets=s.targets, text=s.text) for i, s in enumerate(steps, 1)]


def make_sample(lst: ObjectList, name: str, instruction: str, builders: list[PlanBuilder]) -> Sample:
    steps = to_steps(builders)
    return Sample(
        key=f"{lst.key}/{name}",
        instruction=instruction,
        input=render_objects(lst.objects),
        output=format_plan(steps),
        scene=lst.scene,
        room=lst.room,
        source="expert",
        family=name,
        objects=list(lst.objects),
        steps=steps,
        goal=[g for b in builders for g in b.goals],
        init=[i for b in builders for i in b.inits],
    )


def sample_for(fam: Family, lst: ObjectList, seed: int) -> Sample | None:
    rng = random.Random(f"{seed}:{lst.key}:{fam.name}")
    binding = bind(fam, lst.objects, rng)
    if binding is None:
        return None
    text = rng.choice(fam.phrasings).format(**spoken(binding, rng))
    return make_sample(lst, fam.name, text, [build(fam, binding, rng)])


def compound_for(first: Family, second: Family, lst: ObjectList, seed: int) -> Sample | None:
    """Two simple tasks on disjoint objects, one instruction: "<first> and <second>"."""
    name = f"{first.name}+{second.name}"
    rng = random.Random(f"{seed}:{lst.key}:{name}")
    used: set[str] = set()
    bindings = [bind(f, lst.objects, rng, used) for f in (first, second)]
    if None in bindings:
        return None
    pairs = list(zip((first, second), bindings, strict=True))
    parts = [f.phrasings[0].format(**spoken(b, rng)).rstrip(".!?") for f, b in pairs]
    text = parts[0] + rng.choice(JOINERS) + parts[1][0].lower() + parts[1][1:] + "."
    return make_sample(lst, name, text, [build(f, b, rng) for f, b in pairs])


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
        families = eligible(lst)
        # weighted draw without replacement (Efraimidis-Spirakis keys)
        families.sort(key=lambda f: rng.random() ** (1.0 / f.weight), reverse=True)
        made = 0
        composable = [f for f in families if f.composable]
        if len(composable) >= 2 and rng.random() < COMPOUND_SHARE:
            first, second = rng.sample(composable, 2)
            sample = compound_for(first, second, lst, seed)
            if sample is not None:
                made += 1
                yield sample
        for fam in families:
            if made >= per_list:
                break
            sample = sample_for(fam, lst, seed)
            if sample is not None:
                made += 1
                yield sample
