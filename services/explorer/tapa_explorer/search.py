"""Where to look for a needed object the exploration missed: views aimed at where such things are.

A thing to handle (an apple, a key chain) lies on a surface or in an open receptacle, so the
views go to the receptacles the exploration has already placed in the room (fusion's
``positions``), those where that kind of thing is most often found first (ProcTHOR's receptacle
statistics, ``receptacles.json`` of the procthor package: counts over its generated houses, not
these scenes), from the reachable point about ``STAND_OFF`` away, turned to face it, pitched
down at it. A fixture or appliance (a TV, a light switch) is large and stands in the room: the
exploration missed it for its angle, so the views are the in-between headings at the points
already used, level and pitched down. Each target is seen from two sides: evidence fusion keeps a
place seen in at least two views, and what hides a small thing from one side rarely hides it from
the other. Candidates come best first and never repeat a pose already taken. The constants were
chosen on the validation scenes (needed-object recall, benchmarks/perception_bench.py).
"""

from __future__ import annotations

import functools
import importlib.resources
import json
import logging
import math
from collections.abc import Sequence

import numpy as np

from tapa_shared.needs import PICKUPABLE, Need
from tapa_shared.schemas import ExploreParams, ObjectEvidence, Pose

log = logging.getLogger("tapa.explorer")

# Receptacles a handled object may be found on or in (and seen there), any room: the order when
# the statistics say nothing about a type.
SURFACES = frozenset(
    {"CounterTop", "DiningTable", "CoffeeTable", "SideTable", "Desk", "Dresser", "Shelf", "ShelvingUnit", "TVStand",
     "Bed", "Sofa", "ArmChair", "Chair", "Stool", "Ottoman", "SinkBasin", "Sink", "BathtubBasin", "Bathtub", "Toilet",
     "StoveBurner", "GarbageCan", "Plate", "Bowl", "Pan", "Pot", "Box", "LaundryHamper", "TowelHolder",
     "HandTowelHolder", "ToiletPaperHanger", "Footstool"}
)  # fmt: skip
SEARCH_GRID = 0.25  # metres: the reachable grid a search stands on
STAND_OFF = 0.75  # metres from a surface: near enough for small objects, far enough to see the top
MIN_GAP = 0.4  # metres: closer than this the surface fills the view
OTHER_SIDE = 75.0  # degrees around the target, at least, between its two standing points
PITCH = 10.0  # degrees below the line to the target's centre: its top, where small things lie


@functools.cache
def found_in() -> dict[str, dict[str, float]]:
    """Object type -> {receptacle type: share of that type's placements}; {} without procthor."""
    try:
        path = importlib.resources.files("procthor") / "databases" / "receptacles.json"
        table = json.loads(path.read_text())
    except (ModuleNotFoundError, OSError, ValueError) as exc:
        log.warning("no receptacle statistics (%s): a search tries surfaces in the order they were seen", exc)
        return {}
    by_object: dict[str, dict[str, float]] = {}
    for receptacle, objects in table.items():
        for object_type, stats in objects.items():
            by_object.setdefault(object_type, {})[receptacle] = float(stats.get("p", 0.0))
    return by_object


def likelihood(receptacle: str, missing: Sequence[Need]) -> float:
    """How likely ``receptacle`` holds one of the handled needs (0 for a surface the statistics never name)."""
    table = found_in()
    return max((table.get(t, {}).get(receptacle, 0.0) for n in missing for t in n.types), default=0.0)


def _heading(dx: float, dz: float) -> float:
    """AI2-THOR yaw (0 looks along +z, 90 along +x) facing (dx, dz), in [0, 360)."""
    return round(math.degrees(math.atan2(dx, dz)) % 360.0, 1)


def aimed(
    target: tuple[float, float, float], points: np.ndarray, eye_height: float
) -> list[tuple[tuple[float, float], Pose]]:
    """Views of ``target`` from the reachable point nearest ``STAND_OFF`` from it, then from the best
    point on another side."""
    dx, dz = points[:, 0] - target[0], points[:, 1] - target[2]
    gaps = np.hypot(dx, dz)
    usable = np.flatnonzero(gaps >= MIN_GAP)
    if usable.size == 0:
        return []
    first = int(usable[np.argmin(np.abs(gaps[usable] - STAND_OFF))])
    bearing = np.arctan2(dx, dz)
    apart = np.abs((bearing - bearing[first] + math.pi) % (2 * math.pi) - math.pi)
    other = usable[apart[usable] >= math.radians(OTHER_SIDE)]
    stands = [first] + ([int(other[np.argmin(np.abs(gaps[other] - STAND_OFF))])] if other.size else [])
    views = []
    for i in stands:
        x, z = (float(c) for c in points[i])
        pitch = math.degrees(math.atan2(eye_height - target[1], float(gaps[i]))) + PITCH
        pose = Pose(x=x, z=z, rotation=_heading(target[0] - x, target[2] - z), horizon=round(min(pitch, 75.0), 1))
        views.append(((x, z), pose))
    return views


def swept(standing: Sequence[tuple[float, float]], params: ExploreParams) -> list[tuple[tuple[float, float], Pose]]:
    """The headings half-way between those taken at each standing point, level and at the usual pitch."""
    half = params.rotation / 2.0
    turns = 360 // params.rotation
    return [
        ((x, z), Pose(x=x, z=z, rotation=(t * params.rotation + half) % 360.0, horizon=horizon))
        for horizon in (0.0, params.horizon)
        for (x, z) in standing
        for t in range(turns)
    ]


def candidates(
    missing: Sequence[Need],
    objects: Sequence[ObjectEvidence],
    reachable: np.ndarray,
    standing: Sequence[tuple[float, float]],
    taken: Sequence[Pose],
    params: ExploreParams,
    eye_height: float,
) -> list[tuple[tuple[float, float], Pose]]:
    """(standing point, pose) for every view worth taking, best first, none already taken."""
    views: list[tuple[tuple[float, float], Pose]] = []
    if any(set(n.types) <= PICKUPABLE for n in missing):
        handled = [n for n in missing if set(n.types) <= PICKUPABLE]
        surfaces = [
            (likelihood(o.name, handled), o.views, p)
            for o in objects
            if o.name in SURFACES or likelihood(o.name, handled) > 0
            for p in o.positions
        ]
        surfaces.sort(key=lambda s: (-s[0], -s[1]))  # most likely, then best seen (stable: as fusion placed them)
        for _, _, position in surfaces:
            views += aimed(position, reachable, eye_height)
    views += swept(standing, params)
    seen = {(round(p.x, 2), round(p.z, 2), round(p.rotation % 360.0, 1), round(p.horizon, 1)) for p in taken}
    unique = []
    for point, pose in views:
        key = (round(pose.x, 2), round(pose.z, 2), round(pose.rotation % 360.0, 1), round(pose.horizon, 1))
        if key not in seen:
            seen.add(key)
            unique.append((point, pose))
    return unique
