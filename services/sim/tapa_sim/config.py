"""Configuration of the simulator: section [sim] of the TOML config (env TAPA_SIM_<FIELD>).

Kept free of heavy imports so that listing scenes never loads the renderer.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .geometry import NavRules


@dataclass(frozen=True)
class SimSettings:
    visibility_distance: float = 1.5
    min_visible_pixels: int = 10
    camera_height: float = 1.5  # eye height above the floor: AI2-THOR's default agent has its camera at ~1.5 m
    agent_radius: float = 0.2
    block_height: float = 1.5
    max_pixels: int = 1920 * 1080  # bigger frames are refused: memory and time stay bounded
    cache_dir: str | None = None

    @property
    def rules(self) -> NavRules:
        return NavRules(agent_radius=self.agent_radius, block_height=self.block_height)


@dataclasses.dataclass
class SimConfig:
    """Section [sim] of the config file (env TAPA_SIM_<FIELD>)."""

    backend: str = "builtin"  # "builtin" (pybullet, CPU) or "ai2thor" (needs a Unity build and a display)
    lru_size: int = 8  # scenes kept loaded (each holds a pybullet client)
    visibility_distance: float = 1.5  # metres, as AI2-THOR's default
    min_visible_pixels: int = 10
    camera_height: float = 1.5  # eye height above the floor, metres
    agent_radius: float = 0.2
    block_height: float = 1.5  # objects reaching below this height block the floor
    max_pixels: int = 1920 * 1080  # width × height above this is refused
    jpeg_quality: int = 90
    workers: int = 2  # render threads (renders of one scene are serialised)
    max_request_bytes: int = 1 << 20
    cache_dir: str = ""  # compact scene cache; empty: $TAPA_SIM_CACHE_DIR or ~/.cache/tapa-sim
    ai2thor_executable: str = ""  # local AI2-THOR build (backend "ai2thor")
    ai2thor_platform: str = ""  # e.g. "CloudRendering" (backend "ai2thor")

    def settings(self) -> SimSettings:
        return SimSettings(
            visibility_distance=self.visibility_distance,
            min_visible_pixels=self.min_visible_pixels,
            camera_height=self.camera_height,
            agent_radius=self.agent_radius,
            block_height=self.block_height,
            max_pixels=self.max_pixels,
            cache_dir=self.cache_dir or None,
        )
