"""The ai2thor backend over real ``ai2thor.server.Event`` objects built from real iTHOR metadata.

Unity cannot start here, so ``FakeUnityController`` stands in for ``ai2thor.controller.Controller``
(fake: only its pixels are synthetic; the metadata is the scene's real AI2-THOR metadata and the
events are ai2thor's own ``Event`` class, with its own image and mask decoding).
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from tapa_shared.errors import TapaError
from tapa_shared.ithor import ROOMS
from tapa_shared.schemas import Pose
from tapa_sim.frames import View
from tapa_sim.metadata import source_path

server = pytest.importorskip("ai2thor.server")

from tapa_sim.ai2thor_backend import Ai2thorBackend  # noqa: E402


@pytest.fixture(scope="module")
def raw_scenes() -> dict[str, list[dict]]:
    raw = json.loads(source_path().read_text())
    return {f"FloorPlan{g.base + i + 1}": objs for g in ROOMS for i, objs in enumerate(raw[g.metadata_key])}


class FakeUnityController:
    """Fake of ai2thor's Controller: real metadata, events of ai2thor.server.Event, striped pixels."""

    VISIBLE = 3
    EYE = 0.675  # camera above the agent's position, as AI2-THOR's default agent

    def __init__(self, raw_scenes, **init):
        self.raw_scenes = raw_scenes
        self.init = init
        self.resets = 0
        self.stopped = False
        self.last_event = None
        self.reset(**init)

    def reset(self, scene=None, **params):
        self.resets += 1
        self.init.update(params, scene=scene or self.init["scene"])
        self.objects = copy.deepcopy(self.raw_scenes[self.init["scene"]])
        floor = next(o for o in self.objects if o["objectType"] == "Floor")["axisAlignedBoundingBox"]["center"]
        g = self.init["gridSize"]
        self.reachable = [
            {"x": round(floor["x"] + i * g, 3), "y": 0.9, "z": round(floor["z"] + j * g, 3)}
            for i in (-1, 0, 1)
            for j in (-1, 0, 1)
        ]
        self.agent = {"position": dict(self.reachable[4]), "rotation": {"x": 0, "y": 0, "z": 0}, "cameraHorizon": 0}
        return self._event("Initialize", True, "", None)

    def step(self, action, **kw):
        if action == "GetReachablePositions":
            return self._event(action, True, "", [dict(p) for p in self.reachable])
        if action == "Teleport":
            pos = kw["position"]
            if not any(abs(p["x"] - pos["x"]) < 1e-6 and abs(p["z"] - pos["z"]) < 1e-6 for p in self.reachable):
                return self._event(action, False, "Teleport failed: agent collides with CounterTop", None)
            self.agent = {"position": dict(pos), "rotation": dict(kw["rotation"]), "cameraHorizon": kw["horizon"]}
            return self._event(action, True, "", None)
        return self._event(action, False, f"Invalid action: {action}", None)

    def stop(self):
        self.stopped = True

    def _event(self, action, success, error, result):
        w, h = self.init["width"], self.init["height"]
        shown = [o for o in self.objects if o["objectType"] != "Floor"][: self.VISIBLE]
        for o in self.objects:
            o["visible"] = o in shown
        colours = [{"name": o["objectId"], "color": [10 + i, 20 + i, 30 + i]} for i, o in enumerate(self.objects)]
        colours.append({"name": "Walls|1", "color": [200, 200, 200]})
        metadata = {
            "sceneName": self.init["scene"],
            "lastAction": action,
            "lastActionSuccess": success,
            "errorMessage": error,
            "actionReturn": result,
            "agent": copy.deepcopy(self.agent),
            "cameraPosition": {**self.agent["position"], "y": self.agent["position"]["y"] + self.EYE},
            "objects": self.objects,
            "screenWidth": w,
            "screenHeight": h,
            "colors": colours,
            "depthFormat": "Meters",
        }
        event = server.Event(metadata)
        ids = np.zeros((h, w, 4), dtype=np.uint8)
        ids[..., :3] = colours[-1]["color"]  # a wall everywhere, then one band per shown object
        ids[..., 3] = 255
        for k, o in enumerate(shown):
            index = self.objects.index(o)
            ids[k * h // (self.VISIBLE + 1) : (k + 1) * h // (self.VISIBLE + 1), :, :3] = colours[index]["color"]
        rgb = np.full((h, w, 3), 128, dtype=np.uint8)
        depth = np.full((h, w), 1.25, dtype=np.float32)
        event.add_image(rgb.tobytes())
        event.add_image_ids(ids.tobytes())
        event.add_image_depth(
            depth.tobytes(),
            depth_format=server.DepthFormat.Meters,
            camera_near_plane=0.1,
            camera_far_plane=20.0,
            add_noise=False,
        )
        self.last_event = event
        return event


@pytest.fixture
def backend(raw_scenes):
    made = []

    def factory(**init):
        made.append(FakeUnityController(raw_scenes, **init))
        return made[-1]

    b = Ai2thorBackend(factory=factory)
    b.made = made
    yield b
    b.close()


def test_ai2thor_backend_with_fake_unity_reachable_frame_truth(backend, raw_scenes):
    positions, start = backend.reachable("FloorPlan21", 0.25)
    assert len(positions) == 9 and (start.x, start.z) in positions
    fake = backend.made[0]
    assert fake.init["renderInstanceSegmentation"] and fake.init["renderDepthImage"]

    x, z = positions[0]
    frame = backend.frame("FloorPlan21", Pose(x=x, z=z, rotation=90.0, horizon=30.0), View(64, 48, 90.0))
    assert frame.rgb.shape == (48, 64, 3) and frame.depth.shape == (48, 64)
    assert np.allclose(frame.depth, 1.25)
    objects = raw_scenes["FloorPlan21"]
    shown = [o["objectId"] for o in objects if o["objectType"] != "Floor"][:3]
    assert frame.visible == shown
    assert sorted(frame.instances.values()) == sorted(shown)
    for index, oid in frame.instances.items():
        assert objects[index]["objectId"] == oid and (frame.ids == index).any()
    assert (frame.ids == -1).any()  # the wall is not an object
    assert fake.init["width"] == 64 and fake.agent["rotation"]["y"] == 90.0
    # The camera is AI2-THOR's: its height above the top of the scene's Floor box.
    box = next(o for o in objects if o["objectType"] == "Floor")["axisAlignedBoundingBox"]
    floor_top = box["center"]["y"] + box["size"]["y"] / 2
    assert frame.camera.fov == 90.0
    assert frame.camera.height == pytest.approx(fake.agent["position"]["y"] + fake.EYE - floor_top)

    truth = backend.truth("FloorPlan21")
    assert [o.object_id for o in truth] == [o["objectId"] for o in objects]
    assert backend.plan("FloorPlan21")["objects"]


def test_ai2thor_backend_with_fake_unity_errors(backend):
    with pytest.raises(TapaError) as info:
        backend.frame("FloorPlan21", Pose(x=55.0, z=55.0), View(64, 48, 90.0))
    assert info.value.code == "unreachable" and "collides" in info.value.message
    with pytest.raises(TapaError) as info:
        backend.reachable("FloorPlan9999", 0.25)
    assert info.value.code == "unknown_scene"
    with pytest.raises(TapaError) as info:
        backend.frame("FloorPlan21", Pose(x=0.0, z=0.0), View(4096, 4096, 90.0))
    assert info.value.code == "invalid"


def test_ai2thor_backend_with_fake_unity_resets_only_on_change(backend):
    backend.reachable("FloorPlan1", 0.25)
    backend.reachable("FloorPlan1", 0.25)
    fake = backend.made[0]
    assert fake.resets == 1
    backend.reachable("FloorPlan1", 0.75)
    backend.reachable("FloorPlan201", 0.75)
    assert fake.resets == 3 and fake.init["scene"] == "FloorPlan201"
    backend.close()
    assert fake.stopped


def test_ai2thor_backend_without_unity_answers_unavailable():
    def no_unity(**init):
        raise RuntimeError("no X display and no Vulkan")

    b = Ai2thorBackend(factory=no_unity)
    with pytest.raises(TapaError) as info:
        b.reachable("FloorPlan1", 0.25)
    assert info.value.code == "unavailable" and "Vulkan" in info.value.message
    assert len(b.catalog.scenes) == 120  # the scene list still comes from the metadata
