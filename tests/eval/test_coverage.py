"""Floor and ceiling of view planning, on a real scene of the built-in simulator and on made-up views."""

from __future__ import annotations

import numpy as np
import pytest

from tapa_eval import coverage
from tapa_shared import keys
from tapa_shared.bus import request
from tapa_shared.images import to_image
from tapa_shared.schemas import (
    Camera,
    DetectRequest,
    FrameReply,
    FrameRequest,
    Pose,
    ReachableReply,
    ReachableRequest,
    TruthReply,
    TruthRequest,
)

SCENE = "FloorPlan21"
GRID, ROTATION, HORIZON = 0.75, 90, 30.0


def _frame(mask: np.ndarray, instances: dict[int, str]) -> FrameReply:
    return FrameReply(
        scene=SCENE, pose=Pose(x=0, z=0), camera=Camera(height=1.5, fov=90.0), mask=to_image(mask, "raw"),
        instances=instances,
    )  # fmt: skip


def test_a_type_is_seen_when_one_instance_covers_the_minimum_area():
    mask = np.full((100, 100), -1, dtype=np.int32)
    mask[:10, :6] = 0  # 60 pixels: 0.6 % of the image
    mask[50, :4] = 1  # 4 pixels: under 0.05 %
    mask[60, :3] = 2  # another Apple, too small alone: the type counts by its largest instance
    mask[70:80, :10] = 3  # the floor is no object type
    mask[80:90, :10] = 5  # a sink's basin is read as the sink, as the exact detector reads it
    instances = {0: "Apple|+1", 1: "Mug|+1", 2: "Apple|+2", 3: "Floor|+1", 4: "Bowl|+1", 5: "Sink|+1|SinkBasin"}
    assert coverage.frame_types(_frame(mask, instances)) == {"Apple", "Sink"}  # the Bowl has no pixel
    assert coverage.frame_types(_frame(mask, instances), min_area=0.0003) == {"Apple", "Mug", "Sink"}


def test_greedy_floor_takes_the_largest_gain_first_and_stops_when_all_is_seen():
    views = [frozenset("ab"), frozenset("abc"), frozenset("cd"), frozenset("d"), frozenset(), frozenset("e")]
    assert coverage.greedy_floor(views) == [1, 2, 5]
    refs = coverage.references(views, {"a", "b", "c", "d", "e", "f", "g", "h"})
    assert refs.seen == set("abcde") and refs.floor == 3 and refs.candidates == 6
    assert refs.ceiling == pytest.approx(5 / 8)
    assert refs.recall(["a", "b", "Sofa"]) == pytest.approx(2 / 8)
    assert coverage.greedy_floor([frozenset(), frozenset()]) == []


@pytest.fixture(scope="module")
def real(sim):
    truth = request(sim.session, keys.SIM_TRUTH.key(scene=SCENE), TruthRequest(), TruthReply)
    views = coverage.candidate_types(sim.session, SCENE, GRID, ROTATION, HORIZON)
    return truth, views, coverage.references(views, coverage.scene_types(truth))


def test_references_of_a_real_scene(sim, real):
    truth, views, refs = real
    reach = request(sim.session, keys.SIM_REACHABLE.key(scene=SCENE), ReachableRequest(grid=GRID), ReachableReply)
    assert len(views) == refs.candidates == len(reach.positions) * (360 // ROTATION)
    assert "Floor" not in refs.types and refs.types == {o.object_type for o in truth.objects} - {"Floor"}
    assert refs.seen == set().union(*views) and refs.seen <= refs.types
    # The floor's views see everything the candidates see, each adds something, and fewer than all do it.
    chosen = [views[i] for i in refs.floor_views]
    assert set().union(*chosen) == refs.seen
    assert all(chosen[k] - set().union(*chosen[:k]) for k in range(len(chosen)))
    assert 1 < refs.floor < refs.candidates / 4
    # Types whose every instance is inside a closed receptacle (in FloorPlan21: the soap bottle and
    # the pan in cabinets, the knife in a drawer) are seen by no view: the ceiling is under 1.
    by_id = {o.object_id: o for o in truth.objects}
    inside = {o.object_type for o in truth.objects if any(by_id[p].openable for p in o.parents if p in by_id)}
    elsewhere = {o.object_type for o in truth.objects if not any(by_id[p].openable for p in o.parents if p in by_id)}
    hidden = inside - elsewhere
    assert len(hidden) >= 2 and not hidden & refs.seen
    assert 0.5 < refs.ceiling < 1.0


def test_candidate_types_are_what_the_exact_detector_lists(sim, real):
    """The references count a type seen exactly when the exact detector would list it for that frame."""
    from tapa_detector.config import DetectorConfig
    from tapa_detector.service import Detector

    truth, views, _ = real
    detector = Detector(DetectorConfig(backend="exact", embedding=False), replica="coverage-test")
    vocabulary = sorted({o.object_type for o in truth.objects})
    reach = request(sim.session, keys.SIM_REACHABLE.key(scene=SCENE), ReachableRequest(grid=GRID), ReachableReply)
    poses = coverage.candidates(reach.positions, ROTATION, HORIZON)
    for i in range(0, len(poses), 7):
        frame = request(sim.session, keys.SIM_FRAME.key(scene=SCENE),
                        FrameRequest(pose=poses[i], include=["rgb", "mask"]), FrameReply, timeout=60)  # fmt: skip
        asked = DetectRequest(frame_id=f"c{i}", image=frame.rgb, vocabulary=vocabulary, mask=frame.mask,
                              instances=frame.instances, room=truth.room)  # fmt: skip
        detected = detector.detect(asked)
        assert views[i] == {d.label for d in detected.detections} - {"Floor"}, poses[i]
