"""Multi-view evidence fusion: from per-view detections to one ranked object list.

Detections under ``min_score`` are ignored (the detector's own threshold). Where the frames
had depth, every detection also has a place in the room (``geometry.locate``) and fusion
works on *places*:

1. per label, detections are grouped into places (greedy, strongest first, within
   ``RADIUS`` of a place's running centre);
2. label flicker is undone: a place of label M is dropped when, within ``RADIUS``, a place of
   another label L was seen in at least ``DOMINANCE`` times as many views, and L was seen at
   all in at most ``CO_OCCURRENCE`` of M's views there — a detector that sees one object as
   L from most viewpoints and as M from a few (a real M beside a real L is seen *with* it);
3. a label is kept when one of its places has the support of at least
   ``max(min_views, ceil(min_support * images))`` views — a fixed k raised with the number of
   images, since scattered false positives pile up as images grow while a real object keeps
   being seen — or a surviving detection scored at least ``confident_score``.

Without depth, each label is a single place and step 2 is skipped. The kept list is ranked
by evidence (views, then best score, then name): never cut at random. ``union`` is the
paper's list: every label detected at least once, for comparison.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from tapa_shared.schemas import Detection, ExploreParams, ObjectEvidence

from .geometry import Point3

RADIUS = 0.6  # metres: a place; about the spread of box centres of one object seen from around it
DOMINANCE = 3.0
CO_OCCURRENCE = 0.25


@dataclass
class View:
    index: int
    point: int  # standing point index
    detections: list[Detection]
    locations: list[Point3 | None] | None = None  # per detection, when the frame had depth


@dataclass
class Place:
    label: str
    centre: np.ndarray | None
    views: set[int] = field(default_factory=set)
    points: set[int] = field(default_factory=set)
    scores: dict[int, float] = field(default_factory=dict)  # best score per view
    raw: set[str] = field(default_factory=set)
    _n: int = 0

    def add(self, view: View, det: Detection, location: Point3 | None) -> None:
        if location is not None and self.centre is not None:
            self._n += 1
            self.centre = self.centre + (np.asarray(location) - self.centre) / self._n
        self.views.add(view.index)
        self.points.add(view.point)
        self.scores[view.index] = max(self.scores.get(view.index, 0.0), det.score)
        self.raw.add(det.raw_label or det.label)


def places(views: list[View], min_score: float) -> dict[str, list[Place]]:
    observations = [
        (det.score, view.index, i, view, det, view.locations[i] if view.locations else None)
        for view in views
        for i, det in enumerate(view.detections)
        if det.score >= min_score
    ]
    observations.sort(key=lambda o: (-o[0], o[1], o[2]))  # strongest first, deterministic
    found: dict[str, list[Place]] = defaultdict(list)
    for _, _, _, view, det, location in observations:
        mine = found[det.label]
        target = None
        if location is None:
            target = next((p for p in mine if p.centre is None), None)
        else:
            located = [p for p in mine if p.centre is not None]
            if located:
                gaps = [float(np.linalg.norm(p.centre - location)) for p in located]
                if min(gaps) <= RADIUS:
                    target = located[int(np.argmin(gaps))]
        if target is None:
            target = Place(det.label, None if location is None else np.asarray(location, dtype=float))
            mine.append(target)
        target.add(view, det, location)
    return dict(found)


def undo_flicker(found: dict[str, list[Place]]) -> dict[str, list[Place]]:
    seen_in = {label: set().union(*(p.views for p in ps)) for label, ps in found.items()}
    located = [p for ps in found.values() for p in ps if p.centre is not None]
    kept: dict[str, list[Place]] = defaultdict(list)
    for label, ps in found.items():
        for place in ps:
            flicker = place.centre is not None and any(
                other.label != label
                and len(other.views) >= DOMINANCE * len(place.views)
                and float(np.linalg.norm(other.centre - place.centre)) <= RADIUS
                and len(place.views & seen_in[other.label]) <= CO_OCCURRENCE * len(place.views)
                for other in located
            )
            if not flicker:
                kept[label].append(place)
    return dict(kept)


def required_views(params: ExploreParams, images: int) -> int:
    return max(params.min_views, math.ceil(params.min_support * images))


def _evidence(label: str, ps: list[Place]) -> ObjectEvidence:
    scores: dict[int, float] = {}
    for p in ps:
        for v, s in p.scores.items():
            scores[v] = max(scores.get(v, 0.0), s)
    return ObjectEvidence(
        name=label,
        views=len(scores),
        best_score=round(max(scores.values()), 4),
        mean_score=round(sum(scores.values()) / len(scores), 4),
        points=len(set().union(*(p.points for p in ps))),
        raw_labels=sorted(set().union(*(p.raw for p in ps))),
        positions=[tuple(round(float(c), 2) for c in p.centre) for p in ps if p.centre is not None],
    )


def rank(objects: list[ObjectEvidence]) -> list[ObjectEvidence]:
    return sorted(objects, key=lambda o: (-o.views, -o.best_score, o.name))


def fuse(
    views: list[View], params: ExploreParams, looked_for: frozenset[str] = frozenset()
) -> tuple[list[ObjectEvidence], list[str]]:
    """(kept objects ranked by evidence, naive union of labels sorted by name).

    A label in ``looked_for`` (what a search was for, with views aimed at where it would be)
    is kept from one view: the search's views are few and each looks straight at its target.
    """
    found = places(views, params.min_score)
    union = sorted(found)
    if params.fusion == "union":
        return rank([_evidence(label, ps) for label, ps in found.items()]), union
    need = required_views(params, len(views))
    kept = []
    for label, ps in undo_flicker(found).items():
        enough = 1 if label in looked_for else need
        strong = [p for p in ps if len(p.views) >= enough or max(p.scores.values()) >= params.confident_score]
        if strong:
            kept.append(_evidence(label, strong))
    return rank(kept), union
