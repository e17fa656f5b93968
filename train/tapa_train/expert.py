"""The expert generator: (instruction, plan, goal) samples for an object list without any LLM.

For each object list it finds the families whose required roles can all be bound to listed
objects, draws a few of them (weighted, seeded), binds roles, picks a phrasing and writes the
plan and the goal it reaches. What teaches the planner to generalize beyond the families' words:

- every phrasing goes through a seeded wrapper (``dress``) now and then: a filler before or after
  it ("hey robot,", "when you get a chance"), a politeness frame around an imperative one
  ("would you mind ...?"), lower case, no final period;
- instructions often name objects the way people do ("tap", "telly", "couch": TaPA-Bench's alias
  table, so the judge resolves them) while plans always use the listed names;
- ``compound_share`` of the lists get one compound request chaining two or three simple families
  on disjoint objects in varied ways ("..., then ...", "First ..., then ...", "... before you
  ...", two sentences), with every sub-goal and a plan that does each part in order;
- ``perception_share`` of the samples get their list the way perception gives it (``perceive``):
  a few objects the plan does not need dropped, a false positive or two from the room's pool
  added (the plan never uses them) and the order shuffled.

Each sample is only a candidate: ``filters.run`` keeps it if the judge accepts it.
"""

from __future__ import annotations

import dataclasses
import functools
import random
import re
import string
from collections.abc import Iterable, Iterator

from tapa_shared.plans import PERSON, format_plan, natural_name, render_objects
from tapa_shared.schemas import PlanStep

from .augment import ObjectList
from .dataset import Sample
from .families import FAMILIES, Family, PlanBuilder


@dataclasses.dataclass(frozen=True)
class Mix:
    """The generator's shares (``DataConfig`` carries them from the recipe)."""

    compound_share: float = 0.35  # lists that get one compound request
    three_part_share: float = 0.25  # compounds with three parts instead of two
    perception_share: float = 0.3  # samples whose list has detector-like errors
    dress_share: float = 0.6  # phrasings wrapped with fillers, frames, case and punctuation noise
    alias_share: float = 0.35  # object mentions by an everyday name instead of the listed one


DEFAULT_MIX = Mix()
COMPOUND_SHARE = DEFAULT_MIX.compound_share  # kept for callers of the old constant

# --- how people say it --------------------------------------------------------------------------

PREFIXES = (
    "Hey robot, ", "Robot, ", "Hey, ", "Okay, ", "Ok robot, ", "Please, ", "Hi, ", "Hello robot, ", "So, ",
    "Excuse me, ", "Hey there, ", "Listen, ", "Quick favour: ",
)  # fmt: skip
PREFIXES_IMPERATIVE = ("Please ", "Robot, please ", "Hey robot, please ", "Kindly ", "Now ")
SUFFIXES = (
    " please", ", please", " when you get a chance", " quickly", " right now", " if you can",
    ", thanks", ", thank you", " as soon as possible", " now", " when you have a moment", ", would you",
    " real quick", ", no rush",
)  # fmt: skip
SUFFIXES_IMPERATIVE = (", would you", ", will you", ", could you", " for me, please", " for me")
# Politeness frames around an imperative phrasing ("{}" is the lower-cased command, no period).
FRAMES = (
    "Could you {}?", "Would you {}?", "Can you {}?", "Would you mind helping me: {}?", "Please {}.",
    "I'd like you to {}.", "I need you to {}.", "Will you {}?", "Could you please {}?", "Can you please {}?",
    "Would you be so kind as to {}?", "Mind if I ask you to {}?", "Do me a favour and {}.", "Go and {}.",
    "I want you to {}.", "Just {}.", "Be a dear and {}.",
)  # fmt: skip
IMPERATIVE = re.compile(
    r"^(Put|Bring|Hand|Get|Give|Fetch|Pass|Turn|Switch|Open|Close|Shut|Slice|Cut|Chop|Make|Move|Place|Take|Throw|"
    r"Hang|Replace|Wash|Rinse|Clean|Boil|Cook|Fry|Heat|Warm|Microwave|Pour|Fill|Water|Set|Lay|Store|Keep|Start|"
    r"Toast|Brew|Prepare|Run|Tidy|Clear|Leave|Grab|Carry|Drop|Dump|Bin|Stick|Power|Light|Kill|Find|Use)\b"
)
_ACRONYM = re.compile(r"^(I\b|I'|TV|PC|CD)")
PROPER = {"tv": "TV", "tv remote": "TV remote", "tv set": "TV set", "tv stand": "TV stand", "tv table": "TV table",
          "pc": "PC"}  # fmt: skip


def lower_first(text: str) -> str:
    return text if not text or _ACRONYM.match(text) else text[0].lower() + text[1:]


def upper_first(text: str) -> str:
    return text[:1].upper() + text[1:]


def bare(text: str) -> str:
    """A phrasing without its final punctuation."""
    return text.rstrip(" .!?")


def is_imperative(text: str) -> bool:
    return bool(IMPERATIVE.match(text)) and not re.search(r"[.?!] ", text)


def dress(text: str, rng: random.Random, share: float = DEFAULT_MIX.dress_share) -> str:
    """``text`` as someone might type it: with probability ``share`` one or more of a politeness
    frame (imperatives only), a filler prefix or suffix, all lower case, no final punctuation."""
    if rng.random() >= share:
        return text
    end = text[-1] if text[-1:] in ".!?" else ""
    core = bare(text)
    if is_imperative(core) and rng.random() < 0.4:
        framed = rng.choice(FRAMES).format(lower_first(core))
        core, end = framed[:-1], framed[-1]
        if rng.random() < 0.3:
            core = rng.choice(PREFIXES) + lower_first(core)
    else:
        imperative = is_imperative(core)
        if rng.random() < 0.5:
            core += rng.choice(SUFFIXES + (SUFFIXES_IMPERATIVE if imperative else ()))
        if rng.random() < 0.5:
            prefixes = PREFIXES + (PREFIXES_IMPERATIVE if imperative else ())
            prefix = rng.choice(prefixes)
            if not ("please" in prefix.lower() and "please" in core.lower()):
                core = prefix + lower_first(core)
    if rng.random() < 0.25:
        core = core.lower()
        core = re.sub(r"\btv\b", "TV", core) if rng.random() < 0.5 else core
    r = rng.random()
    if r < 0.3:
        end = ""
    elif r < 0.35 and end == ".":
        end = "!"
    return core + end


@functools.cache
def colloquial() -> dict[str, tuple[str, ...]]:
    """Type -> everyday names that TaPA-Bench's alias table resolves to that type first."""
    from tapa_eval.aliases import ALIASES

    out: dict[str, list[str]] = {}
    for phrase, types in ALIASES.items():
        if types and phrase != natural_name(types[0]) and len(phrase.split()) <= 2:
            out.setdefault(types[0], []).append(PROPER.get(phrase, phrase))
    return {t: tuple(v) for t, v in out.items()}


def bind(
    fam: Family, objects: Iterable[str], rng: random.Random, used: set[str] | None = None
) -> dict[str, str] | None:
    """Role -> object type for this list (objects in ``used`` excluded and then added), or None when
    a role has no object or a few draws find no binding that ``fam.fits``."""
    present = set(objects)
    used = set() if used is None else used
    for _ in range(4):
        taken = set(used)
        binding: dict[str, str] = {}
        for role, types in fam.roles.items():
            choices = [t for t in types if t in present and t not in taken]
            if not choices:
                return None
            binding[role] = rng.choice(choices)
            taken.add(binding[role])
        if fam.fits(binding):
            used |= set(binding.values())
            return binding
    return None


def placeholders(text: str) -> set[str]:
    return {field for _, field, _, _ in string.Formatter().parse(text) if field}


def spoken(binding: dict[str, str], rng: random.Random, share: float = DEFAULT_MIX.alias_share) -> dict[str, str]:
    """How the instruction names each bound object: its natural name, or now and then an alias."""
    names = {}
    for role, typ in binding.items():
        aliases = colloquial().get(typ, ())
        names[role] = rng.choice(aliases) if aliases and rng.random() < share else natural_name(typ)
    return names


def build(fam: Family, binding: dict[str, str], rng: random.Random) -> PlanBuilder:
    builder = PlanBuilder(binding, rng)
    fam.build(builder)
    return builder


def to_steps(builders: list[PlanBuilder]) -> list[PlanStep]:
    steps = [s for b in builders for s in b.steps]
    return [PlanStep(index=i, action=s.action, targets=s.targets, text=s.text) for i, s in enumerate(steps, 1)]


# --- the list as perception gives it ------------------------------------------------------------


@functools.cache
def _pools() -> dict[str, tuple[str, ...]]:
    from .augment import room_pools
    from .scenes import scenes

    return room_pools(scenes("train"))


def needed(builders: list[PlanBuilder]) -> set[str]:
    """Every type a plan or its goal refers to (targets, goal and init arguments, bound roles)."""
    out = {t for b in builders for s in b.steps for t in s.targets}
    out |= {t for b in builders for v in b.b.values() for t in ([v] if isinstance(v, str) else v)}
    for cond in (c for b in builders for c in (*b.goals, *b.inits)):
        for arg in cond[1:]:
            out |= {arg} if isinstance(arg, str) else set(arg)
    out.discard(PERSON)
    return out


def perceive(objects: Iterable[str], keep: set[str], room: str, rng: random.Random) -> list[str]:
    """A detector's view of ``objects``: up to three types not in ``keep`` dropped, one or two false
    positives from the room's pool added (never a type whose name is one of the list's), shuffled."""
    objects = list(objects)
    droppable = [t for t in objects if t not in keep]
    dropped = set(rng.sample(droppable, min(len(droppable), rng.choice((0, 1, 1, 2, 2, 3)))))
    names = {natural_name(t) for t in objects}
    candidates = [t for t in _pools().get(room, ()) if t not in objects and natural_name(t) not in names]
    added = rng.sample(candidates, min(len(candidates), rng.choice((0, 1, 1, 2))))
    out = [t for t in objects if t not in dropped] + added
    rng.shuffle(out)
    return out


def make_sample(
    lst: ObjectList,
    name: str,
    instruction: str,
    builders: list[PlanBuilder],
    rng: random.Random | None = None,
    perception_share: float = 0.0,
) -> Sample:
    steps = to_steps(builders)
    objects = list(lst.objects)
    if rng is not None and rng.random() < perception_share:
        objects = perceive(objects, needed(builders), lst.room, rng)
    return Sample(
        key=f"{lst.key}/{name}",
        instruction=instruction,
        input=render_objects(objects),
        output=format_plan(steps),
        scene=lst.scene,
        room=lst.room,
        source="expert",
        family=name,
        objects=objects,
        steps=steps,
        goal=[g for b in builders for g in b.goals],
        init=[i for b in builders for i in b.inits],
    )


def sample_for(fam: Family, lst: ObjectList, seed: int, mix: Mix = DEFAULT_MIX) -> Sample | None:
    rng = random.Random(f"{seed}:{lst.key}:{fam.name}")
    binding = bind(fam, lst.objects, rng)
    if binding is None:
        return None
    text = rng.choice(fam.phrasings).format(**spoken(binding, rng, mix.alias_share))
    builders = [build(fam, binding, rng)]
    text = dress(text, random.Random(f"{seed}:{lst.key}:{fam.name}:dress"), mix.dress_share)
    noise = random.Random(f"{seed}:{lst.key}:{fam.name}:perceive")
    return make_sample(lst, fam.name, text, builders, noise, mix.perception_share)


# --- compound requests --------------------------------------------------------------------------

# {a} {b} {c}: the parts without final punctuation, first letter lower-cased; {A}: the first one upper-cased.
JOINS2 = (
    "{A} and {b}.", "{A}, then {b}.", "{A} and then {b}.", "{A}. After that, {b}.", "{A}; also {b}.",
    "First {a}, then {b}.", "{A}, and after that {b}.", "{A}. Then {b}.", "{A}, and also {b}.",
    "{A} and {b}, please.", "First {a} and then {b}.", "{A}. Once that's done, {b}.",
)  # fmt: skip
JOINS2_IMPERATIVE = ("{A} before you {b}.", "Before you {b}, {a}.", "{A}, and when you're done, {b}.")
JOINS3 = (
    "{A}, {b} and {c}.", "{A}, then {b}, then {c}.", "First {a}, then {b}, and finally {c}.",
    "{A}. After that, {b}. Then {c}.", "{A}, {b}, and then {c}.", "{A}; also {b} and {c}.",
    "First {a}. Then {b}. Finally, {c}.", "{A} and {b}, then {c}.",
)  # fmt: skip
JOINERS = (" and ", ", then ", " and then ", ". After that, ", "; also ")  # the two-part joins' words
_ENDINGS = re.compile(r"[.?!] ")


def part_text(fam: Family, binding: dict[str, str], rng: random.Random, alias_share: float) -> str:
    """One sub-request: a one-clause phrasing (no comma, one sentence) that names an object, without
    final punctuation."""
    fits = [p for p in fam.phrasings if placeholders(p) and not _ENDINGS.search(bare(p)) and "," not in p]
    imperative = [p for p in fits if is_imperative(p)]
    pool = imperative if imperative and rng.random() < 0.7 else fits or list(fam.phrasings)
    return re.sub(r",? please$", "", bare(rng.choice(pool).format(**spoken(binding, rng, alias_share))))


def join(parts: list[str], rng: random.Random) -> str:
    if len(parts) == 2 and all(is_imperative(p) for p in parts) and rng.random() < 0.2:
        form = rng.choice(JOINS2_IMPERATIVE)
    elif len(parts) == 2 and rng.random() < 0.1:
        return ". ".join(upper_first(p) for p in parts) + "."  # two sentences
    else:
        form = rng.choice(JOINS2 if len(parts) == 2 else JOINS3)
    fields = {k: lower_first(p) for k, p in zip("abc", parts, strict=False)} | {"A": upper_first(parts[0])}
    return upper_first(form.format(**fields))


def compound_for(fams: list[Family], lst: ObjectList, seed: int, mix: Mix = DEFAULT_MIX) -> Sample | None:
    """Two or three simple tasks on disjoint objects in one instruction, the plan doing each in order."""
    name = "+".join(f.name for f in fams)
    rng = random.Random(f"{seed}:{lst.key}:{name}")
    used: set[str] = set()
    bindings = [bind(f, lst.objects, rng, used) for f in fams]
    if any(b is None for b in bindings):
        return None
    pairs = list(zip(fams, bindings, strict=True))
    parts = [part_text(f, b, rng, mix.alias_share) for f, b in pairs]
    text = join(parts, rng)
    builders = [build(f, b, rng) for f, b in pairs]
    dressed = random.Random(f"{seed}:{lst.key}:{name}:dress")
    if dressed.random() < mix.dress_share * 0.5:  # fillers only: a frame around a compound reads oddly
        end = text[-1]
        core = bare(text)
        if dressed.random() < 0.5:
            core = dressed.choice(PREFIXES) + lower_first(core)
        else:
            core += dressed.choice(SUFFIXES)
        text = (core.lower() if dressed.random() < 0.2 else core) + ("" if dressed.random() < 0.3 else end)
    noise = random.Random(f"{seed}:{lst.key}:{name}:perceive")
    return make_sample(lst, name, text, builders, noise, mix.perception_share)


def eligible(lst: ObjectList) -> list[Family]:
    present = set(lst.objects)
    return [
        f
        for f in FAMILIES
        if lst.room in f.rooms and all(any(t in present for t in types) for types in f.roles.values())
    ]


def generate(lists: Iterable[ObjectList], per_list: int = 3, seed: int = 0, mix: Mix = DEFAULT_MIX) -> Iterator[Sample]:
    """Up to ``per_list`` candidate samples per object list, each from a different family."""
    for lst in lists:
        rng = random.Random(f"{seed}:{lst.key}")
        families = eligible(lst)
        # weighted draw without replacement (Efraimidis-Spirakis keys)
        families.sort(key=lambda f: rng.random() ** (1.0 / f.weight), reverse=True)
        made = 0
        composable = [f for f in families if f.composable]
        if len(composable) >= 2 and rng.random() < mix.compound_share:
            n = 3 if len(composable) >= 3 and rng.random() < mix.three_part_share else 2
            sample = compound_for(rng.sample(composable, n), lst, seed, mix)
            if sample is None and n == 3:
                sample = compound_for(rng.sample(composable, 2), lst, seed, mix)
            if sample is not None:
                made += 1
                yield sample
        for fam in families:
            if made >= per_list:
                break
            sample = sample_for(fam, lst, seed, mix)
            if sample is not None:
                made += 1
                yield sample
