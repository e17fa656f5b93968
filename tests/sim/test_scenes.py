"""The 120 iTHOR floor plans from procthor's metadata: loading, cache, navigation, vocabulary."""

from __future__ import annotations

import collections
import json

import pytest

from tapa_shared.ithor import ROOMS
from tapa_sim import metadata
from tapa_sim.geometry import Navigation
from tapa_sim.metadata import catalog, load_scenes


@pytest.fixture(scope="module")
def raw() -> dict:
    return json.loads(metadata.source_path().read_text())


def test_all_120_scenes_load_with_their_room_types():
    scenes = catalog().scenes
    assert len(scenes) == 120
    expected = {f"FloorPlan{g.base + i}": g.room for g in ROOMS for i in range(1, 31)}
    assert {name: s.room for name, s in scenes.items()} == expected


def test_object_counts_per_room_type_match_the_metadata(raw):
    cat = catalog()
    for g in ROOMS:
        for i, objects in enumerate(raw[g.metadata_key]):
            scene = cat.get(f"FloorPlan{g.base + i + 1}")
            assert scene.room == g.room
            assert [o.object_id for o in scene.objects] == [o["objectId"] for o in objects]
        total = sum(len(objs) for objs in raw[g.metadata_key])
        assert sum(len(s.objects) for s in cat.scenes.values() if s.room == g.room) == total


def test_vocabulary_is_the_sorted_types_per_room_type_without_floor(raw):
    vocab = catalog().vocabulary()
    for g in ROOMS:
        types = {o["objectType"] for objs in raw[g.metadata_key] for o in objs} - {"Floor"}
        assert vocab[g.room] == sorted(types)
    # DESIGN.md: kitchens 63, living rooms 50, bedrooms 59, bathrooms 40 distinct types (with Floor).
    assert [len(vocab[r]) for r in ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")] == [62, 49, 58, 39]


def test_compact_cache_is_written_reused_and_rebuilt_when_stale(tmp_path):
    first = load_scenes(tmp_path)
    cache = tmp_path / "ithor-scenes.msgpack"
    assert cache.is_file() and cache.stat().st_size < 10 * 1024 * 1024
    assert load_scenes(tmp_path) == first  # from the cache
    cache.write_bytes(b"garbage")
    assert load_scenes(tmp_path) == first  # rebuilt from the JSON
    assert cache.read_bytes() != b"garbage"


@pytest.mark.parametrize("grid", [0.25, 0.75])
def test_every_scene_has_reachable_points_including_the_start(grid):
    counts = collections.Counter()
    for scene in catalog().scenes.values():
        nav = Navigation(scene)
        points = nav.reachable(grid)
        assert nav.start in points, scene.name
        assert all(nav.standable(x, z) for x, z in points), scene.name
        r = nav.room
        assert all(r.min_x < x < r.max_x and r.min_z < z < r.max_z for x, z in points)
        counts[scene.room] += len(points)
    assert all(n >= 30 for n in counts.values())


def test_reachable_points_are_not_inside_furniture():
    nav = Navigation(catalog().get("FloorPlan21"))
    fridge = next(o for o in nav.scene.objects if o.object_type == "Fridge")
    (x0, _, z0), (x1, _, z1) = fridge.box_min, fridge.box_max
    for x, z in nav.reachable(0.25):
        assert not (x0 <= x <= x1 and z0 <= z <= z1)
    assert not nav.standable(*((x0 + x1) / 2, (z0 + z1) / 2))
    assert not nav.standable(nav.room.min_x + 0.05, nav.start[1])  # against a wall
    assert not nav.standable(nav.room.max_x + 1.0, nav.start[1])  # off the floor


def test_reachable_lattice_steps_by_the_grid():
    nav = Navigation(catalog().get("FloorPlan301"))
    sx, sz = nav.start
    for x, z in nav.reachable(0.75):
        assert abs(round((x - sx) / 0.75) * 0.75 - (x - sx)) < 1e-6
        assert abs(round((z - sz) / 0.75) * 0.75 - (z - sz)) < 1e-6
