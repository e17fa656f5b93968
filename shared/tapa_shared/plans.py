"""The plan text format shared by the planner, the evaluator and the dataset builder.

A plan is written the way the TaPA paper writes it, one step a line, then ``Done``::

    Step 1. Move to the counter top (Target: counter top)
    Step 2. Pour the wine into the mug (Target: wine, mug)
    Done

Targets are written as natural words (``natural_name``) because that is how the object list
is shown to the model; ``resolve_name`` maps a written target back to a scene type. The
special target ``person`` (hand-over to the user) is always allowed.

``parse_plan`` also reads free-text plans from models decoded without a grammar: numbered
lists (``1. Grasp the mug``), ``Step N:`` variants, targets from a ``(Target: ...)`` clause or
else the listed objects named in the sentence. It never raises: lines it cannot read are
reported in ``ParsedPlan.unparsable``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

import msgspec

from .schemas import ATOMIC_ACTIONS, PlanReply, PlanStep

PERSON = "person"  # target for handing an object over to the user; not a scene type
DONE = "Done"

_CAMEL = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
_ASCII_WORD = re.compile(r"[A-Za-z0-9]+")
_SEPARATORS = re.compile(r"[\s_]+")
_RESERVED = re.compile(r"[(),;]")  # the plan format's own punctuation cannot be part of a written name
_ARTICLES = ("the ", "a ", "an ")


def natural_name(object_type: str) -> str:
    """``"CounterTop"`` -> ``"counter top"``, ``"TVStand"`` -> ``"TV stand"``, ``"Mug2"`` -> ``"mug 2"``.

    Acronyms stay upper case; words already separated by spaces or underscores stay
    separated; non-ASCII or punctuated tokens are kept as written (lower-cased) so that
    distinct names stay distinct, except the format's own punctuation ``( ) , ;``, which
    becomes a space so that a written name always fits a ``(Target: ...)`` clause.
    Idempotent: ``natural_name(natural_name(x)) == natural_name(x)``.
    """
    words: list[str] = []
    for token in _SEPARATORS.split(_RESERVED.sub(" ", object_type).strip()):
        if not token:
            continue
        if _ASCII_WORD.fullmatch(token):
            for part in _CAMEL.findall(token):
                words.append(part if len(part) > 1 and part.isupper() else part.lower())
        else:
            words.append(token.lower())
    return " ".join(words)


def _key(text: str) -> str:
    """Case-, space- and article-insensitive comparison key of a written name."""
    text = _SEPARATORS.sub(" ", _RESERVED.sub(" ", text).strip().casefold())
    for article in _ARTICLES:
        if text.startswith(article):
            text = text[len(article) :]
            break
    return re.sub(r"[\s_\-]+", "", text)


def _singular_keys(key: str) -> list[str]:
    keys = []
    if key.endswith("es"):
        keys.append(key[:-2])
    if key.endswith("s"):
        keys.append(key[:-1])
    return keys


class _NameIndex:
    """Written name -> scene type, for one object list (first listed object wins a tie)."""

    def __init__(self, objects: Iterable[str]):
        self.objects = list(dict.fromkeys(objects))
        self.by_key: dict[str, str] = {}
        for obj in self.objects:
            for written in (obj, natural_name(obj)):
                self.by_key.setdefault(_key(written), obj)

    def resolve(self, text: str) -> str | None:
        if text in self.objects:
            return text
        key = _key(text)
        if not key:
            return None
        if key in self.by_key:
            return self.by_key[key]
        for singular in _singular_keys(key):
            if singular in self.by_key:
                return self.by_key[singular]
        return None


def resolve_name(text: str, objects: Sequence[str]) -> str | None:
    """The scene type in ``objects`` that ``text`` names (type or natural words, any case), else None."""
    return _NameIndex(objects).resolve(text)


def render_objects(objects: Iterable[str]) -> str:
    """The object list as the prompt shows it: natural names, comma-separated, each once."""
    return ", ".join(dict.fromkeys(n for n in map(natural_name, objects) if n))


def _clean_text(text: str) -> str:
    """One line without parentheses: the step sentence as the format can carry it."""
    return " ".join(text.replace("(", " ").replace(")", " ").split())


def format_step(index: int, action: str, targets: Sequence[str], text: str) -> str:
    """``Step 3. Pour the wine into the mug (Target: wine, mug)``.

    ``text`` is the step's sentence; it is prefixed with ``action`` unless it already starts
    with it. Targets (scene types) are written as natural words; no clause when empty.
    """
    sentence = _clean_text(text)
    if not sentence.casefold().startswith(action.casefold()):
        sentence = f"{action} {sentence}".strip()
    line = f"Step {index}. {sentence}"
    if targets:
        line += f" (Target: {', '.join(natural_name(t) for t in targets)})"
    return line


def format_plan(steps: Iterable[PlanStep]) -> str:
    """Every step on its own line, then ``Done``."""
    lines = [format_step(s.index, s.action, s.targets, s.text) for s in steps]
    return "\n".join([*lines, DONE])


def format_answer(reply: PlanReply) -> str:
    """A plan reply as people read it: its "cannot: ..." line, or its plan and what it did without."""
    if reply.cannot:
        return reply.cannot
    text = format_plan(reply.steps)
    if reply.skipped:
        text += f"\n(done without what was not found: {', '.join(reply.skipped)})"
    return text


class ParsedPlan(msgspec.Struct, kw_only=True):
    steps: list[PlanStep] = []
    unknown_targets: list[str] = []  # written targets that name no listed object (in order, once each)
    unparsable: list[str] = []  # non-empty lines before Done that are not steps
    done: bool = False  # the plan ended with an explicit Done


_STEP_LINE = re.compile(r"^\s*(?:[-*•]\s*)?(?:step\s*)?(\d{1,3})\s*[.:)\-]\s*(.*\S)\s*$", re.IGNORECASE)
_DONE_LINE = re.compile(r"^\s*(?:step\s*\d{1,3}\s*[.:)\-]\s*)?done\s*[.!]?\s*$", re.IGNORECASE)
_TARGET_PAREN = re.compile(r"\(\s*targets?\s*:\s*([^()]*)\)\s*[.;]?\s*$", re.IGNORECASE)
_TARGET_BARE = re.compile(r"[\s.;,]*\btargets?\s*:\s*(.*)$", re.IGNORECASE)
_TARGET_SPLIT = re.compile(r"\s*[,;]\s*")
_AND_SPLIT = re.compile(r"\s+(?:and|&)\s+", re.IGNORECASE)
_WORD = re.compile(r"[A-Za-z]+")


def _action_forms() -> dict[str, str]:
    """Lower-case word -> atomic action, with simple inflections (grasps, placed, pouring)."""
    forms: dict[str, str] = {}
    for action in ATOMIC_ACTIONS:
        a = action.lower()
        stem = a[:-1] if a.endswith("e") else a
        for form in (a, a + "s", a + "es", a + "ed", a + "d", stem + "ing"):
            forms.setdefault(form, action)
    return forms


_ACTION_FORMS = _action_forms()


def _first_action(text: str) -> str | None:
    for word in _WORD.findall(text):
        action = _ACTION_FORMS.get(word.lower())
        if action:
            return action
    return None


def _named_objects(text: str, index: _NameIndex) -> list[str]:
    """Listed objects named in ``text``, in order of mention; the longest name wins an overlap."""
    hits: list[tuple[int, int, str]] = []
    for obj in index.objects:
        for written in {natural_name(obj), obj}:
            words = written.split()
            if not words:
                continue
            pattern = r"(?<!\w)" + r"[\s_\-]*".join(re.escape(w) for w in words) + r"(?:e?s)?(?!\w)"
            hits.extend((m.start(), -(m.end() - m.start()), obj) for m in re.finditer(pattern, text, re.IGNORECASE))
    found: list[str] = []
    covered_to = -1
    for start, neg_len, obj in sorted(hits):
        if start >= covered_to:
            covered_to = start - neg_len
            if obj not in found:
                found.append(obj)
    return found


def _split_targets(body: str) -> tuple[str, list[str] | None]:
    """Step sentence and its written targets (None when there is no Target clause)."""
    match = _TARGET_PAREN.search(body) or _TARGET_BARE.search(body)
    if not match:
        return body, None
    written = [t.strip(" .") for t in _TARGET_SPLIT.split(match.group(1))]
    return body[: match.start()].rstrip(), [t for t in written if t]


def _resolve_target(name: str, index: _NameIndex, targets: list[str], unknown: list[str]) -> None:
    """Add the scene type ``name`` writes to ``targets``, or ``name`` to ``unknown``.

    "mug and cup" is one target only when no listed name says so; else it is split at "and".
    """
    # Quotes around a name are the writer's ("the 'mug'"), unless a listed name has them (Mug "A").
    resolved = index.resolve(name)
    if resolved is None:
        name = name.strip("'\"`")
        resolved = index.resolve(name) or (PERSON if _key(name) == PERSON else None)
    if resolved is None and _AND_SPLIT.search(name):
        for part in _AND_SPLIT.split(name):
            _resolve_target(part, index, targets, unknown)
    elif resolved is None:
        if name not in unknown:
            unknown.append(name)
    elif resolved not in targets:
        targets.append(resolved)


def parse_plan(text: str, objects: Sequence[str]) -> ParsedPlan:
    """Steps of a plan written as text, resolved against the scene's ``objects``; never raises."""
    index = _NameIndex(objects)
    plan = ParsedPlan()
    for raw_line in text.splitlines():
        line = raw_line.strip()
        if not line:
            continue
        if _DONE_LINE.match(line):
            plan.done = True
            break
        match = _STEP_LINE.match(line)
        sentence, written = _split_targets(match.group(2)) if match else (line, None)
        action = _first_action(sentence) if match else None
        if action is None:
            plan.unparsable.append(line)
            continue
        if written is None:
            targets = _named_objects(sentence, index)
        else:
            targets = []
            for name in written:
                _resolve_target(name, index, targets, plan.unknown_targets)
        plan.steps.append(PlanStep(index=int(match.group(1)), action=action, targets=targets, text=sentence))
    return plan
