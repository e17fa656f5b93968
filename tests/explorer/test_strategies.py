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
        poses = strategies.views(chosen.points, params, chosen.headings)
        if chosen.headings is None:  # the paper's four: every turn by D at each point
            assert len(poses) == 6 * len(chosen.points)
            assert {p.rotation for _, p in poses} == {0, 60, 120, 180, 240, 300}
        else:
            assert {p.rotation for _, p in poses} <= {0, 60, 120, 180, 240, 300}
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


# --- coverage ---------------------------------------------------------------------------------


def _coverage_views(positions, params):
    chosen = strategies.select("coverage", positions, params)
    return chosen, strategies.views(chosen.points, params, chosen.headings)


@pytest.mark.parametrize("scene", SCENES)
def test_coverage_stands_on_reachable_points_with_headings_by_the_unit_angle(reachable, scene):
    fine = reachable(scene, 0.25)
    for rotation in (45, 60):
        params = ExploreParams(grid=0.25, rotation=rotation)
        chosen, poses = _coverage_views(fine, params)
        assert _is_subset(chosen.points, fine)
        assert len(np.unique(chosen.points, axis=0)) == len(chosen.points)  # each point once, its headings together
        assert len(chosen.headings) == len(chosen.points) and all(chosen.headings)
        rotations = [p.rotation for _, p in poses]
        assert all(r % rotation == 0 and 0 <= r < 360 for r in rotations)
        assert len(set(rotations)) > 1  # headings are chosen, not one fixed direction
        assert all(len(set(h)) == len(h) for h in chosen.headings)  # never the same view twice
        assert all(p.horizon == params.horizon for _, p in poses)
        traversal = strategies.views(strategies.select("traversal", fine, params).points, params)
        assert len(poses) < len(traversal) / 10


@pytest.mark.parametrize("scene", SCENES[:2])
def test_coverage_is_deterministic(reachable, scene):
    fine = reachable(scene, 0.25)
    params = ExploreParams(grid=0.25, rotation=60, seed=0)
    (a, poses_a), (b, poses_b) = _coverage_views(fine, params), _coverage_views(list(fine), params)
    assert np.array_equal(a.points, b.points) and a.headings == b.headings and poses_a == poses_b
    _, other_seed = _coverage_views(fine, ExploreParams(grid=0.25, rotation=60, seed=7))
    assert other_seed == poses_a  # nothing random in it: the seed changes nothing


# 90° vertically (the explorer's default) over a 4:3 image: 2·atan(tan(45°)·4/3) across.
HORIZONTAL_FOV = {(320, 240): 106.260205}


def _lattice(origin, grid):
    """Cell of (x, z) on the lattice of the reachable points, and whether it is a tenth of a cell inside it."""

    def cell_of(x, z):
        u, v = (x - origin[0]) / grid, (z - origin[1]) / grid
        i, j = round(u), round(v)
        return (i, j), max(abs(u - i), abs(v - j)) < 0.4

    return cell_of


def _sees(point, rotation, cell, free, cell_of, grid, params) -> bool:
    """An independent restatement of what a coverage view is said to see (a sight line only grazing
    a blocked cell, never more than a tenth of a cell inside it, is let through)."""
    dx, dz = cell[0] - point[0], cell[1] - point[1]
    distance = float(np.hypot(dx, dz))
    if distance > strategies.COVER_RANGE + 1e-9:
        return False
    bearing = np.degrees(np.arctan2(dx, dz))  # the sim's convention: rotation 0 looks along +z
    if abs((bearing - rotation + 180.0) % 360.0 - 180.0) > HORIZONTAL_FOV[(params.width, params.height)] / 2 + 1e-9:
        return False
    target, _ = cell_of(*cell)
    depth = max(1, round(strategies.SURFACE_DEPTH / grid))  # what a view sees over, around the target
    for t in np.linspace(0.0, 1.0, 400):
        where, deep = cell_of(point[0] + t * dx, point[1] + t * dz)
        if deep and where not in free and max(abs(where[0] - target[0]), abs(where[1] - target[1])) > depth:
            return False
    return True


@pytest.mark.parametrize("scene", SCENES)
def test_coverage_sees_the_surface_cells_it_claims(reachable, scene):
    fine = reachable(scene, 0.25)
    params = ExploreParams(grid=0.25, rotation=60)
    chosen, poses = _coverage_views(fine, params)
    cell_of = _lattice(np.min(fine, axis=0), 0.25)  # the reachable points' own lattice
    free = {cell_of(x, z)[0] for x, z in fine}
    surface = {cell_of(x, z)[0] for x, z in chosen.surface}
    assert not surface & free  # surface cells are where the agent cannot stand ...
    depth = round(strategies.SURFACE_DEPTH / 0.25)
    assert all(any((i + a, j + b) in free for a in range(-depth, depth + 1) for b in range(-depth, depth + 1))
               for i, j in surface)  # fmt: skip
    claimed = chosen.covered
    assert len(claimed) >= 0.7 * len(chosen.surface)
    for cell in claimed:  # ... and each one it claims is seen by one of its views
        assert any(_sees((p.x, p.z), p.rotation, cell, free, cell_of, 0.25, params) for _, p in poses), cell


def test_coverage_looks_at_every_side_of_an_obstacle():
    """A 3 m square room with a 1 m block in its middle: the views must see all four faces of the block."""
    grid = 0.25
    cells = [(i, j) for i in range(13) for j in range(13) if not (4 <= i <= 8 and 4 <= j <= 8)]
    chosen = strategies.select("coverage", [(i * grid, j * grid) for i, j in cells], ExploreParams(grid=grid))
    seen = {(round(x / grid), round(z / grid)) for x, z in chosen.covered}
    for face in [(4, 6), (8, 6), (6, 4), (6, 8)]:  # the block's cell in the middle of each face
        assert face in seen, face


def test_a_view_at_rotation_0_looks_along_plus_z():
    params = ExploreParams(grid=1.0, rotation=90)
    assert strategies.horizontal_fov(params) == pytest.approx(HORIZONTAL_FOV[(320, 240)])
    surface = strategies.surface_of(np.array([[0.0, 0.0]]), 1.0)
    cover = strategies.view_cover(surface, np.array([[0.0, 0.0]]), params)
    centres = surface.centres(surface.cells)
    ahead = {tuple(c) for c in centres[cover[0]]}  # row 0: rotation 0
    assert ahead == {(-1.0, 1.0), (0.0, 1.0), (1.0, 1.0)}
    right = {tuple(c) for c in centres[cover[1]]}  # row 1: rotation 90 looks along +x
    assert right == {(1.0, -1.0), (1.0, 0.0), (1.0, 1.0)}


def test_views_take_the_headings_given_per_point():
    params = ExploreParams(rotation=90)
    points = np.array([[0.0, 0.0], [1.0, 2.0]])
    poses = strategies.views(points, params, [[90.0], [0.0, 270.0]])
    assert [(i, p.x, p.z, p.rotation) for i, p in poses] == [
        (0, 0.0, 0.0, 90.0),
        (1, 1.0, 2.0, 0.0),
        (1, 1.0, 2.0, 270.0),
    ]
    assert len(strategies.views(points, params)) == 8  # no headings: every turn by D


def test_coverage_takes_a_view_even_when_each_sees_little(monkeypatch):
    grid = 0.25
    room = [(i * grid, j * grid) for i in range(40) for j in range(40)]  # 10 m square, empty
    monkeypatch.setattr(strategies, "COVER_STOP", 0.5)  # no view sees half of the walls
    chosen = strategies.select("coverage", room, ExploreParams(grid=grid))
    assert len(strategies.views(chosen.points, ExploreParams(grid=grid), chosen.headings)) == 1
    coarse = [(x * 2.0, z * 2.0) for x in range(4) for z in range(3)]  # cells 2 m apart: none within range
    far = strategies.select("coverage", coarse, ExploreParams(grid=2.0, rotation=90))
    assert far.headings is None and len(far.points) == 1  # the centre, looking all around


def test_sight_lines_in_blocks_are_the_same_as_at_once(reachable, monkeypatch):
    points = np.asarray(reachable("FloorPlan222", 0.25))
    surface = strategies.surface_of(points, 0.25)
    whole = strategies.sightlines(surface, points)
    monkeypatch.setattr(strategies, "SAMPLES_AT_ONCE", 1)  # one point per block
    assert np.array_equal(strategies.sightlines(surface, points), whole) and whole.any()
