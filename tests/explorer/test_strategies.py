"""Standing-point strategies on the real scenes' reachable points (from the real simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from tapa_explorer import strategies
from tapa_shared import keys
from tapa_shared.bus import request
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ExploreParams, ReachableReply, ReachableRequest

SCENES = ["FloorPlan21", "FloorPlan222", "FloorPlan323", "FloorPlan424"]


@pytest.fixture(scope="module")
def reachable(stack):
    def get(scene: str, grid: float) -> list[tuple[float, float]]:
        key = keys.SIM_REACHABLE.key(scene=scene)
        return request(stack, key, ReachableRequest(grid=grid), ReachableReply).positions

    return get


def _is_subset(points: np.ndarray, positions) -> bool:
    allowed = {(round(x, 6), round(z, 6)) for x, z in positions}
    return all((round(x, 6), round(z, 6)) in allowed for x, z in points)


@pytest.mark.parametrize("scene", SCENES)
def test_every_strategy_stands_on_reachable_points(reachable, scene):
    fine, coarse = reachable(scene, 0.25), reachable(scene, 0.75)
    assert len(fine) > len(coarse) > 0
    params = ExploreParams(grid=0.75, ratio=1.0, rotation=60, seed=0)
    for name in strategies.STRATEGIES:
        chosen = strategies.select(name, coarse, params)
        assert len(chosen.points) >= 1
        assert _is_subset(chosen.points, coarse), name
        poses = strategies.views(chosen.points, params)
        assert len(poses) == 6 * len(chosen.points)
        assert {p.rotation for _, p in poses} == {0, 60, 120, 180, 240, 300}
        assert all(p.horizon == params.horizon for _, p in poses)


@pytest.mark.parametrize("scene", SCENES)
def test_counts_match_the_definitions(reachable, scene):
    fine, coarse = reachable(scene, 0.25), reachable(scene, 0.75)
    trav_fine = strategies.select("traversal", fine, ExploreParams(grid=0.25))
    trav_coarse = strategies.select("traversal", coarse, ExploreParams(grid=0.75))
    assert len(trav_fine.points) == len(fine) > len(trav_coarse.points) == len(coarse)

    one_percent = strategies.select("random", coarse, ExploreParams(ratio=1.0, seed=3))
    assert len(one_percent.points) == max(1, round(len(coarse) / 100))
    half = strategies.select("random", fine, ExploreParams(ratio=50.0, seed=3))
    assert len(half.points) == round(len(fine) / 2)
    again = strategies.select("random", fine, ExploreParams(ratio=50.0, seed=3))
    other = strategies.select("random", fine, ExploreParams(ratio=50.0, seed=4))
    assert np.array_equal(half.points, again.points) and not np.array_equal(half.points, other.points)

    centre = strategies.select("centre", fine, ExploreParams())
    pts = np.asarray(fine)
    distances = ((pts - pts.mean(axis=0)) ** 2).sum(axis=1)
    assert len(centre.points) == 1
    assert np.isclose(((centre.points[0] - pts.mean(axis=0)) ** 2).sum(), distances.min())


@pytest.mark.parametrize("scene", SCENES)
def test_blockwise_k_is_bounded_and_chosen_by_the_elbow(reachable, scene):
    coarse = reachable(scene, 0.75)
    params = ExploreParams(grid=0.75, max_k=8, seed=0)
    chosen = strategies.select("blockwise", coarse, params)
    assert 1 <= chosen.k <= min(8, len(coarse))
    assert len(chosen.wcss) == min(8, len(coarse))  # K = 1..max_k, not 1..N
    assert all(a >= b - 1e-9 for a, b in zip(chosen.wcss, chosen.wcss[1:], strict=False))
    assert chosen.k == strategies.elbow(chosen.wcss)
    assert 1 <= len(chosen.points) <= chosen.k  # centroids snapped to reachable points (distinct)
    assert _is_subset(chosen.points, coarse)
    again = strategies.select("blockwise", coarse, params)
    assert np.array_equal(chosen.points, again.points)


def test_elbow_on_synthetic_clusters():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0], [6, 0], [0, 6], [6, 6]])
    points = np.concatenate([c + rng.normal(0, 0.3, (40, 2)) for c in centres])
    chosen = strategies.select("blockwise", points.tolist(), ExploreParams(max_k=10))
    assert chosen.k == 4
    assert strategies.elbow([100.0]) == 1
    assert strategies.elbow([100.0, 10.0]) == 2
    assert strategies.elbow([100.0, 99.0]) == 1
    assert strategies.elbow([5.0, 5.0, 5.0]) == 1


@pytest.mark.parametrize(
    "params, strategy, needle",
    [
        (ExploreParams(rotation=7), "blockwise", "must divide 360"),
        (ExploreParams(rotation=100), "traversal", "must divide 360"),
    ],
)
def test_bad_parameters_fail_before_any_work(params, strategy, needle):
    with pytest.raises(TapaError, match=needle) as info:
        strategies.select(strategy, [(0.0, 0.0)], params)
    assert info.value.code == ErrorCode.INVALID


def test_no_reachable_point_is_a_clear_error():
    with pytest.raises(TapaError, match="no reachable point") as info:
        strategies.select("centre", [], ExploreParams())
    assert info.value.code == ErrorCode.UNREACHABLE
