"""The iTHOR floor plans as object lists, read straight from the procthor wheel's metadata.

This is the one place the dataset tools touch procthor's files (offline dataset building; the
simulator serves the same data over the bus). ``ai2thor-object-metadata.json`` holds the full
``metadata['objects']`` of 30 floor plans per room type; list index ``i`` is
``FloorPlan(base + i + 1)``. Plans x1–x20 train, x21–x25 validate, x26–x30 test (the paper's
split); ``scenes("train")`` can never return a validation or test plan.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from importlib import resources
from typing import Literal

Split = Literal["train", "val", "test"]

# metadata key, room type (schemas.RoomType), floor-plan base number, placement-annotation key
ROOMS: tuple[tuple[str, str, int, str], ...] = (
    ("kitchens", "Kitchen", 0, "inKitchens"),
    ("living_rooms", "LivingRoom", 200, "inLivingRooms"),
    ("bedrooms", "Bedroom", 300, "inBedrooms"),
    ("bathrooms", "Bathroom", 400, "inBathrooms"),
)
ROOM_TYPES = tuple(r[1] for r in ROOMS)
SPLITS: dict[str, range] = {"train": range(1, 21), "val": range(21, 26), "test": range(26, 31)}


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


def split_of(scene: str) -> Split:
    """``"FloorPlan224"`` -> ``"val"``; raises ValueError for anything that is not an iTHOR plan."""
    number = int(scene.removeprefix("FloorPlan")) if scene.removeprefix("FloorPlan").isdigit() else -1
    local = number % 100
    if not scene.startswith("FloorPlan") or number // 100 not in (0, 2, 3, 4) or not 1 <= local <= 30:
        raise ValueError(f"{scene!r} is not an iTHOR floor plan (FloorPlan1-30, 201-230, 301-330, 401-430)")
    return next(s for s, r in SPLITS.items() if local in r)  # type: ignore[return-value]


def scenes(split: Split = "train") -> list[Scene]:
    """Every floor plan of ``split``, kitchens first, each as its distinct object types."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {sorted(SPLITS)}")
    meta = _metadata()
    out = []
    for key, room, base, _ in ROOMS:
        for local in SPLITS[split]:
            objects = meta[key][local - 1]
            types = tuple(sorted({o["objectType"] for o in objects}))
            out.append(Scene(scene=f"FloorPlan{base + local}", room=room, objects=types))
    return out


def placement_allowed(room: str) -> dict[str, bool]:
    """Object type -> may it be placed in this room type (procthor's annotations, >0 means yes).

    Types without an annotation (Floor, Cabinet, StoveBurner, ...) are fixed parts of a room and
    are absent from the mapping: augmentation never adds or removes them.
    """
    key = next(r[3] for r in ROOMS if r[1] == room)
    return {t: bool(v) for t, v in _placement()[key].items() if v is not None}


FLAGS = ("pickupable", "openable", "toggleable", "sliceable", "receptacle")


@functools.cache
def type_flags() -> dict[str, dict[str, bool]]:
    """Object type -> AI2-THOR's interaction flags, by majority over the training plans' instances.

    Augmented lists mix types from several plans, so the judge's world for such a list is built
    from these per-type flags rather than from one plan's instances.
    """
    counts: dict[str, dict[str, int]] = {}
    meta = _metadata()
    for key, _, _, _ in ROOMS:
        for local in SPLITS["train"]:
            for o in meta[key][local - 1]:
                c = counts.setdefault(o["objectType"], dict.fromkeys(("n", *FLAGS), 0))
                c["n"] += 1
                for flag in FLAGS:
                    c[flag] += bool(o[flag])
    return {t: {f: 2 * c[f] >= c["n"] for f in FLAGS} for t, c in counts.items()}
