"""Evidence fusion on synthetic views: thresholds, support that grows with images, places, ranking, union."""

from __future__ import annotations

import msgspec

from tapa_explorer.fusion import View, fuse, required_views
from tapa_shared.schemas import Detection, ExploreParams


def _det(label: str, score: float = 0.8, raw: str = "") -> Detection:
    return Detection(label=label, score=score, box=(0, 0, 10, 10), raw_label=raw or label)


def test_single_weak_sightings_are_dropped_and_repeated_ones_kept():
    views = [
        View(0, 0, [_det("Sofa", 0.7, "couch"), _det("Lamp", 0.6)]),
        View(1, 0, [_det("Sofa", 0.8), _det("Sofa", 0.5)]),  # two boxes in one view count once
        View(2, 1, [_det("Sofa", 0.75), _det("Vase", 0.95), _det("Ghost", 0.1)]),
    ]
    objects, union = fuse(views, ExploreParams())
    assert union == ["Lamp", "Sofa", "Vase"]  # "Ghost" is under min_score even for the union
    assert [o.name for o in objects] == ["Sofa", "Vase"]  # Vase: once but confident (>= 0.9)
    sofa = objects[0]
    assert (sofa.views, sofa.points, sofa.best_score) == (3, 2, 0.8)
    assert sofa.raw_labels == ["Sofa", "couch"]
    assert abs(sofa.mean_score - (0.7 + 0.8 + 0.75) / 3) < 1e-3


def test_union_mode_is_the_papers_list():
    views = [View(0, 0, [_det("Sofa")]), View(1, 0, [_det("Lamp", 0.4)])]
    objects, union = fuse(views, ExploreParams(fusion="union"))
    assert [o.name for o in objects] == ["Sofa", "Lamp"] and union == ["Lamp", "Sofa"]


def test_required_views_grow_with_the_number_of_images():
    params = ExploreParams(min_views=2, min_support=0.01)
    assert required_views(params, 24) == 2
    assert required_views(params, 800) == 8
    assert required_views(ExploreParams(), 800) == 16  # default min_support 2 %
    # A false positive seen in 5 of 800 views is dropped; a real object seen in 40 is kept.
    views = [View(i, i // 6, [_det("Mug")] if i < 40 else []) for i in range(800)]
    for i in range(5):
        views[100 + 97 * i].detections.append(_det("Cup", 0.6))
    objects, union = fuse(views, params)
    assert [o.name for o in objects] == ["Mug"] and union == ["Cup", "Mug"]


def test_ranking_is_by_evidence_never_random():
    views = [View(i, 0, [_det("A", 0.6)] + ([_det("B", 0.9)] if i < 3 else []) + [_det("C", 0.7)]) for i in range(5)]
    objects, _ = fuse(views, ExploreParams())
    assert [o.name for o in objects] == ["C", "A", "B"]  # views first, then best score
    assert msgspec.to_builtins(fuse(views, ExploreParams())[0]) == msgspec.to_builtins(objects)


def _located(n_views: int, plan) -> list[View]:
    """Views whose detections carry room positions: ``plan(i) -> [(label, score, (x, y, z))]``."""
    views = []
    for i in range(n_views):
        found = plan(i)
        views.append(View(i, i // 6, [_det(lab, sc) for lab, sc, _ in found], [loc for _, _, loc in found]))
    return views


def test_label_flicker_at_one_place_is_undone():
    # A mug at (1, 0.9, 1) seen in 40 views, called "Cup" in 4 others (never together with Mug).
    views = _located(44, lambda i: [("Mug" if i < 40 else "Cup", 0.65, (1.0 + 0.01 * (i % 5), 0.9, 1.0))])
    objects, union = fuse(views, ExploreParams(min_support=0.0))
    assert [o.name for o in objects] == ["Mug"] and union == ["Cup", "Mug"]
    assert objects[0].positions and abs(objects[0].positions[0][0] - 1.02) < 0.05


def test_distinct_objects_at_one_place_both_stay():
    # A mug on a table: seen together, so neither explains the other away.
    table, mug = ("DiningTable", 0.9, (2.0, 0.7, 2.0)), ("Mug", 0.65, (2.1, 0.8, 2.0))
    views = _located(30, lambda i: [table, mug] if i < 8 else [table])
    objects, _ = fuse(views, ExploreParams())
    assert [o.name for o in objects] == ["DiningTable", "Mug"]


def test_scattered_sightings_of_a_label_do_not_add_up():
    # "Vase" 6 times, each at a different place far apart: no place has the support of 2 views.
    views = _located(300, lambda i: [("Vase", 0.5, (float(i // 50) * 2.0, 1.0, 0.0))] if i % 50 == 0 else [])
    assert fuse(views, ExploreParams(min_support=0.0))[0] == []
    no_depth = [View(v.index, v.point, v.detections) for v in views]
    assert [o.name for o in fuse(no_depth, ExploreParams(min_support=0.0))[0]] == ["Vase"]  # without depth it would


def test_what_a_search_looked_for_is_kept_from_one_view():
    views = [View(0, 0, [_det("Sofa"), _det("KeyChain", 0.5)]), View(1, 0, [_det("Sofa")])]
    assert [o.name for o in fuse(views, ExploreParams())[0]] == ["Sofa"]
    kept = fuse(views, ExploreParams(), looked_for=frozenset({"KeyChain"}))[0]
    assert [o.name for o in kept] == ["Sofa", "KeyChain"]
    assert fuse(views, ExploreParams(min_score=0.6), looked_for=frozenset({"KeyChain"}))[0][-1].name == "Sofa"
