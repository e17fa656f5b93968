"""The built-in simulator: loaded scenes (navigation + renderer) in a bounded LRU, frames, visibility.

Visibility rule (AI2-THOR's, on pixels): an object is visible in a view when at least
``min_visible_pixels`` of its pixels show and lie within ``visibility_distance`` (1.5 m) of the
camera. Occluded parts have no pixels, so an object behind a wall is never visible, and a
large object counts when its near part is close enough even if its centre is not.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError

from .config import SimSettings
from .geometry import RES, Navigation
from .metadata import Catalog, SceneData, catalog
from .render import Camera, SceneRenderer, View

MAX_SIDE = 4096
HORIZON_LIMIT = 90.0


@dataclass
class Frame:
    """One rendered view with what it shows."""

    rgb: np.ndarray
    depth: np.ndarray
    ids: np.ndarray  # object index per pixel, -1 for none
    instances: dict[int, str]  # object index -> objectId, for indices present in ``ids``
    visible: list[str]  # objectIds visible by the rule above, in scene order


def check_size(width: object, height: object, fov: object, settings: SimSettings) -> tuple[int, int, float]:
    """Validate a frame size and field of view, raising ``invalid`` with a sentence."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise TapaError(ErrorCode.INVALID, f"{name} must be an integer number of pixels, got {value!r}")
        if not 1 <= value <= MAX_SIDE:
            raise TapaError(ErrorCode.INVALID, f"{name} must be between 1 and {MAX_SIDE} pixels, got {value}")
    if width * height > settings.max_pixels:  # type: ignore[operator]
        raise TapaError(
            ErrorCode.INVALID,
            f"{width}×{height} is {width * height} pixels, over this simulator's limit of "  # type: ignore[operator]
            f"{settings.max_pixels} (sim.max_pixels)",
        )
    fov_f = check_number(fov, "fieldOfView")
    if not 1.0 < fov_f < 179.0:
        raise TapaError(ErrorCode.INVALID, f"fieldOfView must be between 1 and 179 degrees, got {fov_f:g}")
    return int(width), int(height), fov_f  # type: ignore[arg-type]


def check_grid(grid: object) -> float:
    value = check_number(grid, "gridSize")
    if not RES <= value <= 5.0:
        raise TapaError(ErrorCode.INVALID, f"grid size must be {RES} m (the floor raster) to 5 m, got {value:g}")
    return value


def check_number(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TapaError(ErrorCode.INVALID, f"{name} must be a finite number, got {value!r}")
    return float(value)


class LoadedScene:
    """A scene ready to use: its data, navigation, and (created on first use) a renderer."""

    def __init__(self, data: SceneData, settings: SimSettings):
        self.data = data
        self.settings = settings
        self.nav = Navigation(data, settings.rules)
        self.lock = threading.Lock()  # one pybullet client, one thread at a time
        self._renderer: SceneRenderer | None = None
        self._closed = False

    @property
    def name(self) -> str:
        return self.data.name

    def check_pose(self, x: object, z: object, horizon: object = 0.0) -> tuple[float, float, float]:
        xf, zf, hf = check_number(x, "x"), check_number(z, "z"), check_number(horizon, "horizon")
        if not -HORIZON_LIMIT <= hf <= HORIZON_LIMIT:
            raise TapaError(ErrorCode.INVALID, f"horizon must be between -90 and 90 degrees, got {hf:g}")
        if not self.nav.standable(xf, zf):
            raise TapaError(
                ErrorCode.UNREACHABLE,
                f"({xf:g}, {zf:g}) is not free floor of {self.name} reachable from the start "
                "(inside furniture, behind a wall or off the floor)",
                {"x": xf, "z": zf},
            )
        return xf, zf, hf

    def render(self, x: float, z: float, rotation: float, horizon: float, width: int, height: int, fov: float) -> Frame:
        """Render the view of an already validated pose, and what it shows."""
        cam = Camera(x, z, rotation % 360.0, horizon, self.settings.camera_height, width, height, fov)
        with self.lock:
            if self._renderer is None:
                self._renderer = SceneRenderer(self.nav)
            view = self._renderer.render(cam)
            if self._closed:  # evicted while this request held it: free the client again
                self._renderer.close()
                self._renderer = None
        return self._describe(view, fov)

    def _describe(self, view: View, fov: float) -> Frame:
        objects = self.data.objects
        flat = view.ids.ravel()
        dist = view.distance(fov).ravel()
        shown = flat >= 0
        counts = np.bincount(flat[shown], minlength=len(objects))
        near = shown & (dist <= self.settings.visibility_distance)
        near_counts = np.bincount(flat[near], minlength=len(objects))
        present = np.flatnonzero(counts)
        return Frame(
            rgb=view.rgb,
            depth=view.depth,
            ids=view.ids,
            instances={int(i): objects[i].object_id for i in present},
            visible=[objects[i].object_id for i in np.flatnonzero(near_counts >= self.settings.min_visible_pixels)],
        )

    def close(self) -> None:
        with self.lock:
            self._closed = True
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None


class Simulator:
    """Scenes by name, with at most ``lru_size`` loaded at once (memory stays bounded)."""

    def __init__(self, settings: SimSettings = SimSettings(), lru_size: int = 8):
        if lru_size < 1:
            raise ValueError("lru_size must be at least 1")
        self.settings = settings
        self.catalog: Catalog = catalog(settings.cache_dir)
        self.lru_size = lru_size
        self._loaded: OrderedDict[str, LoadedScene] = OrderedDict()
        self._lock = threading.Lock()

    def data(self, name: str) -> SceneData:
        data = self.catalog.get(name) if isinstance(name, str) else None
        if data is None:
            raise TapaError(
                ErrorCode.UNKNOWN_SCENE,
                f"unknown scene {name!r}: use one of the iTHOR floor plans FloorPlan1-30, 201-230, 301-330, 401-430",
                {"scene": str(name)},
            )
        return data

    def scene(self, name: str) -> LoadedScene:
        data = self.data(name)
        evicted = []
        with self._lock:
            loaded = self._loaded.get(name)
            if loaded is None:
                loaded = self._loaded[name] = LoadedScene(data, self.settings)
            self._loaded.move_to_end(name)
            while len(self._loaded) > self.lru_size:
                evicted.append(self._loaded.popitem(last=False)[1])
        for old in evicted:  # outside the LRU lock: closing waits for a render in progress
            old.close()
        return loaded

    def loaded(self) -> list[str]:
        with self._lock:
            return list(self._loaded)

    def close(self) -> None:
        with self._lock:
            scenes, self._loaded = list(self._loaded.values()), OrderedDict()
        for s in scenes:
            s.close()
