"""The ``ai2thor`` backend: the same ``Backend`` interface over ``ai2thor.controller.Controller``.

Used with ``[sim] backend = "ai2thor"`` where the optional extra is installed
(``pip install 'tapa-sim[ai2thor]'``) and a Unity build can start (a display or
CloudRendering with Vulkan). One controller serves every scene, one request at a time; it is
reset when the scene, grid size, frame size or field of view changes. Scene list, room types
and vocabulary come from the same iTHOR metadata as the built-in backend; reachable positions,
frames, masks, visibility and ground truth come from AI2-THOR itself.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import Camera, Pose

from .config import SimConfig
from .frames import Frame, View, check_grid, check_pose, check_view
from .geometry import Navigation, plan_data, room_of
from .metadata import SceneData, SceneObject, catalog, object_from_ai2thor

ControllerFactory = Callable[..., Any]


def default_factory(executable: str, platform: str) -> ControllerFactory:
    """``ai2thor.controller.Controller`` with a local build and/or platform if given."""

    def make(**init: Any) -> Any:
        try:
            import ai2thor.controller
            import ai2thor.platform
        except ImportError:
            raise TapaError(
                ErrorCode.UNAVAILABLE, "backend 'ai2thor' needs the ai2thor package: pip install 'tapa-sim[ai2thor]'"
            ) from None
        extra: dict[str, Any] = {}
        if executable:
            extra["local_executable_path"] = executable
        if platform:
            extra["platform"] = getattr(ai2thor.platform, platform)
        return ai2thor.controller.Controller(**init, **extra)

    return make


class Ai2thorBackend:
    name = "ai2thor"

    def __init__(self, config: SimConfig | None = None, factory: ControllerFactory | None = None):
        """``factory`` makes the controller (default: ai2thor's, with ``config``'s build and platform)."""
        self.config = config or SimConfig()
        self.catalog = catalog(self.config.cache_dir)
        self._factory = factory or default_factory(self.config.ai2thor_executable, self.config.ai2thor_platform)
        self._controller: Any = None
        self._params: dict[str, Any] = {}
        self._lock = threading.Lock()  # one Unity process, one request at a time
        self._start: Pose | None = None

    def _ensure(self, scene: str, **params: Any) -> Any:
        """The last event with ``scene`` loaded and ``params`` in force (caller holds the lock)."""
        self.catalog.require(scene)
        wanted = {**self._params, **params, "scene": scene}
        if self._controller is None:
            init = {
                "gridSize": 0.25,
                "width": 300,
                "height": 300,
                "fieldOfView": 90.0,
                **wanted,
                "visibilityDistance": self.config.visibility_distance,
                "renderDepthImage": True,
                "renderInstanceSegmentation": True,
            }
            try:
                self._controller = self._factory(**init)
            except TapaError:
                raise
            except Exception as exc:  # no build, no display, no Vulkan: say so, keep serving
                msg = f"AI2-THOR could not start: {type(exc).__name__}: {exc}"
                raise TapaError(ErrorCode.UNAVAILABLE, msg) from None
            self._params = {k: init[k] for k in ("gridSize", "width", "height", "fieldOfView")}
            self._params["scene"] = scene
            event = self._controller.last_event
        elif wanted != self._params:
            event = self._controller.reset(**wanted)
            self._params = wanted
        else:
            return self._controller.last_event
        agent = event.metadata["agent"]
        self._start = Pose(
            x=agent["position"]["x"],
            z=agent["position"]["z"],
            rotation=agent["rotation"]["y"],
            horizon=agent["cameraHorizon"],
        )
        return event

    def reachable(self, scene: str, grid: float) -> tuple[list[tuple[float, float]], Pose]:
        grid = check_grid(grid)
        with self._lock:
            self._ensure(scene, gridSize=grid)
            event = self._controller.step(action="GetReachablePositions")
            if not event.metadata["lastActionSuccess"]:
                raise TapaError(ErrorCode.INTERNAL, f"GetReachablePositions failed: {event.metadata['errorMessage']}")
            positions = sorted((float(p["x"]), float(p["z"])) for p in event.metadata["actionReturn"] or [])
            return positions, self._start  # type: ignore[return-value]

    def frame(self, scene: str, pose: Pose, view: View) -> Frame:
        floor_y = room_of(self.catalog.require(scene)).floor_y
        view = check_view(view, self.config.max_pixels)
        pose = check_pose(pose)
        with self._lock:
            event = self._ensure(scene, width=view.width, height=view.height, fieldOfView=view.fov)
            y = event.metadata["agent"]["position"]["y"]
            event = self._controller.step(
                action="Teleport",
                position={"x": pose.x, "y": y, "z": pose.z},
                rotation={"x": 0.0, "y": pose.rotation, "z": 0.0},
                horizon=pose.horizon,
                standing=True,
            )
            if not event.metadata["lastActionSuccess"]:
                raise TapaError(
                    ErrorCode.UNREACHABLE,
                    f"AI2-THOR refused the pose ({pose.x:g}, {pose.z:g}) in {scene}: {event.metadata['errorMessage']}",
                    {"x": pose.x, "z": pose.z},
                )
            # AI2-THOR places its camera itself (camera_height is the built-in renderer's): report its
            # height above the floor surface as the built-in backend measures it (the Floor's top).
            camera = Camera(height=event.metadata["cameraPosition"]["y"] - floor_y, fov=view.fov)
            return frame_of_event(event, camera)

    def truth(self, scene: str) -> list[SceneObject]:
        with self._lock:
            event = self._ensure(scene)
            return [object_from_ai2thor(o) for o in event.metadata["objects"]]

    def plan(self, scene: str) -> dict:
        data = SceneData(name=scene, room=self.catalog.require(scene).room, objects=tuple(self.truth(scene)))
        return plan_data(Navigation(data, self.config))

    def close(self) -> None:
        with self._lock:
            if self._controller is not None:
                self._controller.stop()
                self._controller = None


def frame_of_event(event: Any, camera: Camera) -> Frame:
    """A ``Frame`` from an ``ai2thor.server.Event`` taken with ``camera`` (instance masks -> object index per pixel)."""
    objects = event.metadata["objects"]
    index = {o["objectId"]: i for i, o in enumerate(objects)}
    rgb = np.ascontiguousarray(event.frame, dtype=np.uint8)
    ids = np.full(rgb.shape[:2], -1, dtype=np.int32)
    masks = event.instance_masks
    for object_id in masks:  # walls, ceiling and other non-objects stay -1
        if object_id in index:
            ids[np.asarray(masks[object_id], dtype=bool)] = index[object_id]
    depth = event.depth_frame
    depth = np.zeros(rgb.shape[:2], np.float32) if depth is None else np.ascontiguousarray(depth, dtype=np.float32)
    present = np.unique(ids)
    return Frame(
        rgb=rgb,
        depth=depth,
        ids=ids,
        instances={int(i): objects[i]["objectId"] for i in present if i >= 0},
        visible=[o["objectId"] for o in objects if o.get("visible")],
        camera=camera,
    )
