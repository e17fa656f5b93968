"""One interface, two simulators: the built-in CPU renderer (default) and a real AI2-THOR build.

The service only talks to a ``Backend``. Every method raises ``TapaError`` for bad input
(``unknown_scene``, ``unreachable``, ``invalid``) so the service can answer and go on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from .config import SimConfig, SimSettings
from .geometry import plan_data
from .metadata import SceneObject
from .simulator import Frame, Simulator, check_grid, check_size


@dataclass(frozen=True)
class Start:
    x: float
    z: float
    rotation: float = 0.0
    horizon: float = 0.0


class Backend(Protocol):
    name: str

    def scenes(self) -> list[tuple[str, str]]:
        """(scene, room type) of every scene, in floor plan order."""
        ...

    def room(self, scene: str) -> str: ...

    def vocabulary(self) -> dict[str, list[str]]: ...

    def reachable(self, scene: str, grid: float) -> tuple[list[tuple[float, float]], Start]: ...

    def frame(self, scene: str, x: float, z: float, rotation: float, horizon: float, width: int, height: int,
              fov: float) -> Frame: ...  # fmt: skip

    def truth(self, scene: str) -> list[SceneObject]: ...

    def plan(self, scene: str) -> dict:
        """Plain data for ``drawing.draw_map`` (room, objects, start)."""
        ...

    def close(self) -> None: ...


class BuiltinBackend:
    """The iTHOR floor plans from procthor's metadata, rendered by pybullet on the CPU."""

    name = "builtin"

    def __init__(self, settings: SimSettings = SimSettings(), lru_size: int = 8):
        self.sim = Simulator(settings, lru_size)
        self.settings = settings

    def scenes(self) -> list[tuple[str, str]]:
        return [(name, data.room) for name, data in self.sim.catalog.scenes.items()]

    def room(self, scene: str) -> str:
        return self.sim.data(scene).room

    def vocabulary(self) -> dict[str, list[str]]:
        return self.sim.catalog.vocabulary()

    def reachable(self, scene: str, grid: float) -> tuple[list[tuple[float, float]], Start]:
        nav = self.sim.scene(scene).nav
        return nav.reachable(check_grid(grid)), Start(*nav.start)

    def frame(self, scene: str, x: float, z: float, rotation: float, horizon: float, width: int, height: int,
              fov: float) -> Frame:  # fmt: skip
        loaded = self.sim.scene(scene)
        width, height, fov = check_size(width, height, fov, self.settings)
        x, z, horizon = loaded.check_pose(x, z, horizon)
        return loaded.render(x, z, rotation, horizon, width, height, fov)

    def truth(self, scene: str) -> list[SceneObject]:
        return list(self.sim.data(scene).objects)

    def plan(self, scene: str) -> dict:
        return plan_data(self.sim.scene(scene).nav)

    def close(self) -> None:
        self.sim.close()


def make_backend(config: SimConfig) -> Backend:
    """The backend that ``config.backend`` names, configured from [sim]."""
    if config.lru_size < 1:
        raise ValueError(f"[sim] lru_size must be at least 1, got {config.lru_size}")
    if config.backend == "builtin":
        return BuiltinBackend(config.settings(), config.lru_size)
    if config.backend == "ai2thor":
        from .ai2thor_backend import Ai2thorBackend  # needs the optional [ai2thor] extra

        return Ai2thorBackend(
            config.settings(), executable=config.ai2thor_executable or None, platform=config.ai2thor_platform or None
        )
    raise ValueError(f"[sim] backend must be 'builtin' or 'ai2thor', got {config.backend!r}")
