"""One interface, two simulators: the built-in CPU renderer (default) and a real AI2-THOR build.

The service and the command line only talk to a ``Backend``, made by ``make_backend`` from
``[sim]``. Every method raises ``TapaError`` for bad input (``unknown_scene``, ``unreachable``,
``invalid``) so the service can answer and go on. The scene list, room types and vocabulary are
the iTHOR metadata's (``catalog``), the same for both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from tapa_shared.schemas import Pose

from .ai2thor_backend import Ai2thorBackend
from .config import SimConfig
from .frames import Frame, View
from .metadata import Catalog, SceneObject
from .simulator import BuiltinBackend


class Backend(Protocol):
    name: str
    catalog: Catalog

    def reachable(self, scene: str, grid: float) -> tuple[list[tuple[float, float]], Pose]:
        """Reachable (x, z) on a grid of spacing ``grid``, and the start pose."""
        ...

    def frame(self, scene: str, pose: Pose, view: View) -> Frame: ...

    def truth(self, scene: str) -> list[SceneObject]: ...

    def plan(self, scene: str) -> dict:
        """Plain data for ``drawing.draw_map`` (title, room, objects, start)."""
        ...

    def close(self) -> None: ...


BACKENDS: dict[str, Callable[[SimConfig], Backend]] = {"builtin": BuiltinBackend, "ai2thor": Ai2thorBackend}


def make_backend(config: SimConfig) -> Backend:
    """The backend that ``config.backend`` names (``SimConfig`` checked the name), configured from [sim]."""
    return BACKENDS[config.backend](config)
