"""What every backend takes and gives besides the scene: the view, the frame, and the checks on them.

A frame is asked for with a ``Pose`` (``tapa_shared.schemas``) and a ``View``; the checks raise
``invalid`` with a sentence, so every backend refuses bad input with the same code and words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import Camera, Pose

from .geometry import RES

MAX_SIDE = 4096
HORIZON_LIMIT = 90.0


@dataclass(frozen=True)
class View:
    """The picture asked for at a pose: its size in pixels and its vertical field of view."""

    width: int
    height: int
    fov: float  # degrees, AI2-THOR's fieldOfView


@dataclass
class Frame:
    """One rendered view with what it shows."""

    rgb: np.ndarray
    depth: np.ndarray
    ids: np.ndarray  # object index per pixel, -1 for none
    instances: dict[int, str]  # object index -> objectId, for indices present in ``ids``
    visible: list[str]  # objectIds visible by the backend's rule, in scene order
    camera: Camera  # what it was taken with: eye height above the floor, field of view


def check_number(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TapaError(ErrorCode.INVALID, f"{name} must be a finite number, got {value!r}")
    return float(value)


def check_view(view: View, max_pixels: int) -> View:
    """``view`` with a float field of view, if its size and field of view can be rendered."""
    for name, value in (("width", view.width), ("height", view.height)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise TapaError(ErrorCode.INVALID, f"{name} must be an integer number of pixels, got {value!r}")
        if not 1 <= value <= MAX_SIDE:
            raise TapaError(ErrorCode.INVALID, f"{name} must be between 1 and {MAX_SIDE} pixels, got {value}")
    if view.width * view.height > max_pixels:
        raise TapaError(
            ErrorCode.INVALID,
            f"{view.width}×{view.height} is {view.width * view.height} pixels, over this simulator's limit of "
            f"{max_pixels} (sim.max_pixels)",
        )
    fov = check_number(view.fov, "fieldOfView")
    if not 1.0 < fov < 179.0:
        raise TapaError(ErrorCode.INVALID, f"fieldOfView must be between 1 and 179 degrees, got {fov:g}")
    return View(view.width, view.height, fov)


def check_pose(pose: Pose) -> Pose:
    """``pose`` in floats, if each number is finite and the horizon within ±90 degrees."""
    checked = Pose(
        x=check_number(pose.x, "x"),
        z=check_number(pose.z, "z"),
        rotation=check_number(pose.rotation, "rotation"),
        horizon=check_number(pose.horizon, "horizon"),
    )
    if not -HORIZON_LIMIT <= checked.horizon <= HORIZON_LIMIT:
        raise TapaError(ErrorCode.INVALID, f"horizon must be between -90 and 90 degrees, got {checked.horizon:g}")
    return checked


def check_grid(grid: object) -> float:
    value = check_number(grid, "gridSize")
    if not RES <= value <= 5.0:
        raise TapaError(ErrorCode.INVALID, f"grid size must be {RES} m (the floor raster) to 5 m, got {value:g}")
    return value
