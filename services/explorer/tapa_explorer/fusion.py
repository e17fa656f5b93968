"""Multi-view evidence fusion: from per-view detections to one ranked object list.

Every detection below ``min_score`` is ignored (the detector's own threshold). A label is
kept when the views support it:

* seen in at least ``max(min_views, ceil(min_support * images))`` views — a fixed k, raised
  with the number of images because false positives that appear in random views pile up as
  images grow (the paper's traversal problem), while a real object keeps being seen; or
* seen once with a score of at least ``confident_score``.

The kept list is ranked by evidence (views, then best score, then name): never cut at random.
``union`` is the paper's list: every label detected at least once, for comparison.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

from tapa_shared.schemas import Detection, ExploreParams, ObjectEvidence


@dataclass
class _Tally:
    views: set[int] = field(default_factory=set)
    points: set[int] = field(default_factory=set)
    scores: list[float] = field(default_factory=list)  # best score per view
    raw: set[str] = field(default_factory=set)


@dataclass
class View:
    index: int
    point: int
    detections: list[Detection]


def tally(views: Iterable[View], min_score: float) -> dict[str, _Tally]:
    found: dict[str, _Tally] = defaultdict(_Tally)
    for view in views:
        best: dict[str, float] = {}
        for det in view.detections:
            if det.score < min_score:
                continue
            best[det.label] = max(best.get(det.label, 0.0), det.score)
            found[det.label].raw.add(det.raw_label or det.label)
        for label, score in best.items():
            t = found[label]
            t.views.add(view.index)
            t.points.add(view.point)
            t.scores.append(score)
    return {label: t for label, t in found.items() if t.views}


def _evidence(label: str, t: _Tally) -> ObjectEvidence:
    return ObjectEvidence(
        name=label,
        views=len(t.views),
        best_score=round(max(t.scores), 4),
        mean_score=round(sum(t.scores) / len(t.scores), 4),
        points=len(t.points),
        raw_labels=sorted(t.raw),
    )


def rank(objects: list[ObjectEvidence]) -> list[ObjectEvidence]:
    return sorted(objects, key=lambda o: (-o.views, -o.best_score, o.name))


def required_views(params: ExploreParams, images: int) -> int:
    return max(params.min_views, math.ceil(params.min_support * images))


def fuse(views: list[View], params: ExploreParams) -> tuple[list[ObjectEvidence], list[str]]:
    """(kept objects ranked by evidence, naive union of labels sorted by name)."""
    tallies = tally(views, params.min_score)
    union = sorted(tallies)
    everything = [_evidence(label, t) for label, t in tallies.items()]
    if params.fusion == "union":
        return rank(everything), union
    need = required_views(params, len(views))
    kept = [o for o in everything if o.views >= need or o.best_score >= params.confident_score]
    return rank(kept), union
