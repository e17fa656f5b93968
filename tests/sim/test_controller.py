"""``tapa_sim.Controller``: AI2-THOR's API over the built-in CPU renderer, on real iTHOR scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tapa_sim import Controller
from tapa_sim.config import SimConfig
from tapa_sim.metadata import catalog

W, H = 160, 120


@pytest.fixture(scope="module")
def ctrl():
    c = Controller(scene="FloorPlan21", width=W, height=H, fieldOfView=90, gridSize=0.25)
    yield c
    c.stop()


def _reachable(c: Controller) -> list[dict]:
    event = c.step(action="GetReachablePositions")
    assert event.metadata["lastActionSuccess"], event.metadata["errorMessage"]
    return event.metadata["actionReturn"]


def _face(c: Controller, object_type: str, near: float, far: float):
    """A reachable pose looking straight at a real object of the scene, its centre at the image centre."""
    eye_h = c.last_event.metadata["cameraPosition"]["y"]
    for obj in c.last_event.metadata["objects"]:
        if obj["objectType"] != object_type:
            continue
        centre = obj["axisAlignedBoundingBox"]["center"]
        for p in _reachable(c):
            d = math.hypot(centre["x"] - p["x"], centre["z"] - p["z"])
            if not near <= d <= far:
                continue
            yaw = math.degrees(math.atan2(centre["x"] - p["x"], centre["z"] - p["z"]))
            horizon = math.degrees(math.atan2(eye_h - centre["y"], d))
            event = c.step(action="Teleport", position=p, rotation=dict(x=0, y=yaw, z=0), horizon=horizon)
            assert event, event.metadata["errorMessage"]
            masks = event.instance_masks
            if obj["objectId"] in masks and masks[obj["objectId"]][H // 2, W // 2]:
                return obj["objectId"], event
    raise AssertionError(f"no reachable pose {near}-{far} m in front of a {object_type}")


def test_metadata_has_ai2thor_names(ctrl):
    event = ctrl.step(action="Pass")
    m = event.metadata
    assert {"objects", "agent", "actionReturn", "lastActionSuccess", "errorMessage", "sceneName"} <= set(m)
    assert m["sceneName"] == "FloorPlan21" and m["lastActionSuccess"] is True
    assert {"position", "rotation", "cameraHorizon"} <= set(m["agent"])
    obj = m["objects"][0]
    for key in ("objectId", "objectType", "visible", "position", "axisAlignedBoundingBox", "pickupable", "receptacle"):
        assert key in obj
    assert len(obj["axisAlignedBoundingBox"]["cornerPoints"]) == 8
    assert event.frame.shape == (H, W, 3) and event.frame.dtype == np.uint8
    assert event.depth_frame.shape == (H, W) and event.depth_frame.dtype == np.float32
    assert len(m["objects"]) == len(catalog().get("FloorPlan21").objects)


def test_teleport_to_reachable_succeeds_and_to_a_wall_fails(ctrl):
    points = _reachable(ctrl)
    assert points and all(set(p) == {"x", "y", "z"} for p in points)
    target = points[len(points) // 2]
    event = ctrl.step(action="Teleport", position=target, rotation=dict(x=0, y=270, z=0), horizon=0)
    assert event.metadata["lastActionSuccess"]
    assert event.metadata["agent"]["position"]["x"] == pytest.approx(target["x"])
    assert event.metadata["agent"]["rotation"]["y"] == pytest.approx(270)

    floor = next(o for o in event.metadata["objects"] if o["objectType"] == "Floor")
    wall_x = floor["axisAlignedBoundingBox"]["center"]["x"] - floor["axisAlignedBoundingBox"]["size"]["x"] / 2
    bad = ctrl.step(action="Teleport", position=dict(x=wall_x, y=0.9, z=target["z"]))
    assert bad.metadata["lastActionSuccess"] is False and bad.metadata["errorMessage"]
    assert bad.metadata["agent"]["position"]["x"] == pytest.approx(target["x"])  # did not move
    assert not ctrl.step(action="TeleportFull", position=dict(x=99.0, y=0.9, z=0.0), rotation=0, horizon=0)


def test_rotate_look_move(ctrl):
    start = _reachable(ctrl)[0]
    ctrl.step(action="Teleport", position=start, rotation=0, horizon=0)
    assert ctrl.step(action="RotateRight", degrees=45).metadata["agent"]["rotation"]["y"] == pytest.approx(45)
    assert ctrl.step(action="RotateLeft", degrees=90).metadata["agent"]["rotation"]["y"] == pytest.approx(315)
    assert ctrl.step(action="RotateLeft").metadata["agent"]["rotation"]["y"] == pytest.approx(225)
    assert ctrl.step(action="LookDown").metadata["agent"]["cameraHorizon"] == pytest.approx(30)
    assert ctrl.step(action="LookUp", degrees=60).metadata["agent"]["cameraHorizon"] == pytest.approx(-30)
    assert not ctrl.step(action="LookUp", degrees=10)  # AI2-THOR's 30 degree limit
    for action in ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight"):
        event = ctrl.step(action=action)
        if event:
            pos = event.metadata["agent"]["position"]
            assert ctrl.step(action="Teleport", position=pos), "moves only end on free floor"


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        (dict(action="Fly"), "Invalid action"),
        (dict(action="RotateRight", degrees="a lot"), "degrees"),
        (dict(action="Teleport", position=dict(x="left", y=0, z=0)), "x"),
        (dict(action="Teleport", position=[1, 2, 3]), "position"),
        (dict(action="Teleport", horizon=float("nan")), "horizon"),
        (dict(action="MoveAhead", speed=3), "speed"),
        (dict(action="TeleportFull", position=dict(x=0, y=0, z=0)), "missing"),
    ],
)
def test_bad_actions_fail_the_ai2thor_way(ctrl, kwargs, needle):
    event = ctrl.step(**kwargs)
    assert event.metadata["lastActionSuccess"] is False
    assert needle in event.metadata["errorMessage"]
    assert ctrl.step(action="Pass")  # still serving


def test_bad_scene_and_sizes_raise_like_ai2thor():
    with pytest.raises(ValueError, match="FloorPlan999"):
        Controller(scene="FloorPlan999")
    for size in (dict(width=0), dict(height=-3), dict(width=4096, height=4096), dict(width="big")):
        with pytest.raises(ValueError):
            Controller(scene="FloorPlan1", **size)
    with pytest.raises(ValueError, match="unsupported"):
        Controller(scene="FloorPlan1", renderFancyShadows=True)


def test_rendering_is_deterministic_byte_identical():
    pose = dict(action="Teleport", rotation=dict(x=0, y=135, z=0), horizon=20)
    frames = []
    for _ in range(2):
        with Controller(scene="FloorPlan301", width=W, height=H) as c:
            p = _reachable(c)[3]
            e = c.step(position=p, **pose)
            frames.append((e.frame.tobytes(), e.depth_frame.tobytes(), e.instance_ids.tobytes()))
    assert frames[0] == frames[1]


def test_instance_mask_ids_are_real_object_ids(ctrl):
    scene_ids = {o.object_id for o in catalog().get("FloorPlan21").objects}
    seen = set()
    for yaw in (0, 90, 180, 270):
        event = ctrl.step(action="Teleport", position=_reachable(ctrl)[10], rotation=yaw, horizon=30)
        masks = event.instance_masks
        assert masks and set(masks) <= scene_ids
        for m in masks.values():
            assert m.shape == (H, W) and m.dtype == bool and m.any()
        union = np.zeros((H, W), dtype=int)
        for m in masks.values():
            union += m
        assert union.max() == 1  # masks do not overlap
        seen |= set(masks)
        colours = event.instance_segmentation_frame
        oid = next(iter(masks))
        assert (colours[masks[oid]] == event.object_id_to_color[oid]).all()
    assert len(seen) > 10


def test_object_right_of_the_camera_is_in_the_right_half(ctrl):
    oid, event = _face(ctrl, "Fridge", 1.0, 2.5)
    turned = ctrl.step(action="RotateLeft", degrees=30)  # the fridge is now to the right
    cols = np.flatnonzero(turned.instance_masks[oid].any(axis=0))
    assert cols.mean() > W / 2


def test_object_one_metre_in_front_is_visible_and_not_beyond_visibility_distance():
    with Controller(scene="FloorPlan21", width=W, height=H) as c:
        oid, event = _face(c, "Fridge", 0.8, 1.2)
        assert next(o for o in event.metadata["objects"] if o["objectId"] == oid)["visible"]
        # The same view with a visibility distance shorter than the fridge is far: not visible.
        c.reset(visibilityDistance=0.3)
        p = event.metadata["agent"]
        again = c.step(action="Teleport", position=p["position"], rotation=p["rotation"], horizon=p["cameraHorizon"])
        assert oid in again.instance_masks
        assert not next(o for o in again.metadata["objects"] if o["objectId"] == oid)["visible"]


def test_objects_inside_a_closed_fridge_or_behind_the_camera_are_not_visible():
    with Controller(scene="FloorPlan1", width=W, height=H) as c:
        oid, event = _face(c, "Fridge", 0.8, 1.2)
        inside = [o for o in event.metadata["objects"] if oid in (o["parentReceptacles"] or [])]
        assert inside, "FloorPlan1's closed fridge holds an egg in the metadata"
        for o in inside:
            assert o["distance"] < 2.5 and not o["visible"] and o["objectId"] not in event.instance_masks
        back = c.step(action="RotateRight", degrees=180)
        assert oid not in back.instance_masks
        assert not next(o for o in back.metadata["objects"] if o["objectId"] == oid)["visible"]


def test_min_visible_pixels_is_configurable():
    with Controller(scene="FloorPlan21", width=W, height=H, settings=SimConfig(min_visible_pixels=W * H + 1)) as c:
        _, event = _face(c, "Fridge", 0.8, 1.2)
        assert not any(o["visible"] for o in event.metadata["objects"])
