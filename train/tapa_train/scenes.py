"""The iTHOR floor plans as object lists, read straight from the procthor wheel's metadata.

This is the one place the dataset tools touch procthor's files (offline dataset building; the
simulator serves the same data over the bus). ``ai2thor-object-metadata.json`` holds the full
``metadata['objects']`` of 30 floor plans per room type, laid out and split as
``tapa_shared.ithor`` says; ``scenes("train")`` can never return a validation or test plan.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from importlib import resources

from tapa_shared.ithor import ROOMS, SPLITS, Split, scene_name


@dataclasses.dataclass(frozen=True)
class Scene:
    scene: str  # "FloorPlan201"
    room: str  # "LivingRoom"
    objects: tuple[str, ...]  # distinct AI2-THOR object types, sorted


def _database(name: str):
    return resources.files("procthor").joinpath("databases", name)


@functools.cache
def _metadata() -> dict:
    with _database("ai2thor-object-metadata.json").open("rb") as f:
        return json.load(f)


@functools.cache
def _placement() -> dict:
    with _database("placement-annotations.json").open("rb") as f:
        return json.load(f)


def scenes(split: Split = "train") -> list[Scene]:
    """Every floor plan of ``split``, kitchens first, each as its distinct object types."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {sorted(SPLITS)}")
    meta = _metadata()
    out = []
    for group in ROOMS:
        for local in SPLITS[split]:
            objects = meta[group.metadata_key][local - 1]
            types = tuple(sorted({o["objectType"] for o in objects}))
            out.append(Scene(scene=scene_name(group, local), room=group.room, objects=types))
    return out


def placement_allowed(room: str) -> dict[str, bool]:
    """Object type -> may it be placed in this room type (procthor's annotations, >0 means yes).

    Types without an annotation (Floor, Cabinet, StoveBurner, ...) are fixed parts of a room and
    are absent from the mapping: augmentation never adds or removes them.
    """
    key = next(g.placement_key for g in ROOMS if g.room == room)
    return {t: bool(v) for t, v in _placement()[key].items() if v is not None}
