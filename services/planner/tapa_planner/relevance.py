"""The object list as the model reads it: the objects an instruction is about first, the tail trimmed.

A kitchen lists about 40 types, and the small model plans worse from a long list than from a short
one. ``prompt_objects`` ranks a list by relevance to the instruction: what it names or needs
(``tapa_shared.needs``), then what its verbs act on (switching wants toggleable things, putting
wants receptacles, opening wants openable ones, pouring and watering want containers and water,
cutting wants knives and what can be cut), then the rest as given. It may keep only the first
``limit`` objects of that ranking for the prompt, but never drops a needed one; the grammar and
the step checker still take every listed object.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from tapa_shared import ithor, needs
from tapa_shared.errors import ErrorCode, TapaError

ORDERS = ("given", "relevance")

_CONTAINERS = frozenset(
    {"Bottle", "Bowl", "Cup", "Kettle", "Mug", "Pot", "WateringCan", "WineBottle", "Faucet", "Sink", "SinkBasin"}
)
# Verb stems -> the kinds of objects those verbs act on.
_VERBS: tuple[tuple[re.Pattern[str], frozenset[str]], ...] = (
    (re.compile(r"\b(turn|switch|light|dark|bright|watch|power|start|boil|heat|warm|toast|cook)\w*"), ithor.TOGGLEABLE),
    (re.compile(r"\b(put|place|store|leave|set|move|tidy|clear|bring|take|hang|throw)\w*"), ithor.RECEPTACLE),
    (re.compile(r"\b(open|close|shut)\w*"), ithor.OPENABLE),
    (re.compile(r"\b(pour|fill|water|drink|thirsty|wash|rinse|clean)\w*"), _CONTAINERS),
    (re.compile(r"\b(cut|slice|chop|dice|sandwich|salad)\w*"), ithor.SLICEABLE | {"Knife", "ButterKnife"}),
)


def tiers(instruction: str, objects: Sequence[str]) -> dict[str, int]:
    """Each object's relevance tier: 0 needed (named or implied), 1 acted on by a verb, 2 the rest."""
    text = instruction.casefold()
    wanted = needs.needs_of(instruction)
    acted_on = frozenset().union(*(kinds for verb, kinds in _VERBS if verb.search(text)))
    return {o: 0 if any(n.met_by([o]) for n in wanted) else 1 if o in acted_on else 2 for o in objects}


def check_order(order: str) -> None:
    if order not in ORDERS:
        raise TapaError(ErrorCode.INVALID, f"list_order {order!r} is unknown: use {' or '.join(ORDERS)}")


def prompt_objects(instruction: str, objects: Sequence[str], order: str, limit: int) -> list[str]:
    """The list the prompt shows: ``order`` "given" or "relevance" (a stable sort by tier); at most
    ``limit`` objects (0: all), the least relevant dropped first and a needed one never."""
    check_order(order)
    whole = limit <= 0 or len(objects) <= limit
    if whole and order == "given":  # the default: nothing to rank (no reading of the instruction per plan)
        return list(objects)
    tier = tiers(instruction, objects)
    ranked = sorted(objects, key=tier.__getitem__)
    if whole:
        return ranked
    keep = set(ranked[: max(limit, sum(t == 0 for t in tier.values()))])
    return [o for o in (ranked if order == "relevance" else objects) if o in keep]
