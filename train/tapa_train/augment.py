"""The paper's scene expansion: 80 training floor plans -> thousands of plausible object lists.

Per room type the pool is every type seen in that room type's *training* plans that procthor's
placement annotations allow there (so no toilet ever lands in a kitchen). A variant swaps some
of a plan's movable objects for pool objects it lacks, then subsamples the movable ones; fixed
parts (floor, cabinets, stove burners: types without an annotation) always stay. Each variant
draws from its own RNG seeded by (seed, scene, index), so one variant never depends on how
many others were made, and the validation/test plans cannot leak in because the pool and the
bases come from ``scenes("train")`` only.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Iterator

from tapa_shared.ithor import ROOM_TYPES

from .scenes import Scene, placement_allowed, scenes


@dataclasses.dataclass(frozen=True)
class ObjectList:
    key: str  # "FloorPlan12/v007": unique, stable across runs with the same seed
    scene: str  # the floor plan this list was derived from
    room: str
    objects: tuple[str, ...]  # sorted AI2-THOR types


def room_pools(train: list[Scene]) -> dict[str, tuple[str, ...]]:
    """Room type -> types seen in that room's training plans and allowed there by procthor."""
    pools: dict[str, tuple[str, ...]] = {}
    for room in ROOM_TYPES:
        allowed = placement_allowed(room)
        seen = {t for s in train if s.room == room for t in s.objects}
        pools[room] = tuple(sorted(t for t in seen if allowed.get(t)))
    return pools


def variant(
    base: Scene,
    index: int,
    pool: tuple[str, ...],
    seed: int,
    swap_fraction: float = 0.25,
    keep_range: tuple[float, float] = (0.7, 1.0),
) -> ObjectList:
    """Variant ``index`` of ``base`` (index 0 is the plan itself, unchanged)."""
    key = f"{base.scene}/v{index:03d}"
    if index == 0:
        return ObjectList(key=key, scene=base.scene, room=base.room, objects=base.objects)
    rng = random.Random(f"{seed}:{key}")
    allowed = placement_allowed(base.room)
    # Types the annotations do not mark as placeable here (structure, or a real plan's oddity
    # such as a kitchen Sink annotated 0) are what the room is: they always stay.
    fixed = [t for t in base.objects if not allowed.get(t)]
    movable = [t for t in base.objects if allowed.get(t)]
    absent = [t for t in pool if t not in base.objects]
    n_swap = rng.randint(1, max(1, round(len(movable) * swap_fraction))) if movable and absent else 0
    out_set = set(rng.sample(movable, min(n_swap, len(movable))))
    swapped_in = rng.sample(absent, min(len(out_set), len(absent)))
    movable = [t for t in movable if t not in out_set] + swapped_in
    keep = rng.uniform(*keep_range)
    kept = [t for t in movable if rng.random() < keep] or movable[:1]
    return ObjectList(key=key, scene=base.scene, room=base.room, objects=tuple(sorted({*fixed, *kept})))


def expand(total: int = 6400, seed: int = 0) -> Iterator[ObjectList]:
    """``total`` object lists spread evenly over the 80 training plans (plan order, then variant)."""
    if total < 1:
        raise ValueError("total must be at least 1")
    train = scenes("train")
    pools = room_pools(train)
    per_scene, extra = divmod(total, len(train))
    for n, base in enumerate(train):
        for i in range(per_scene + (1 if n < extra else 0)):
            yield variant(base, i, pools[base.room], seed)
