"""Where a detection is in the room: its box back-projected with the frame's depth.

Camera model of AI2-THOR (and of the built-in simulator): eye at ``camera.height`` above the
floor, yaw ``rotation`` (0 looks along +z, 90 along +x), pitch ``horizon`` (positive looks
down), vertical field of view ``camera.fov``, square pixels; depth is metres along the view
axis. The camera is the one the frame says it was taken with (``FrameReply.camera``): the sim
owns the agent's eye height, the explorer never assumes it.
"""

from __future__ import annotations

import math

import numpy as np

from tapa_shared.schemas import Camera, Pose

Point3 = tuple[float, float, float]
DEPTH_QUANTILE = 30  # the object is usually in front of what shows around it inside its box


def locate(box: tuple[float, float, float, float], depth: np.ndarray, pose: Pose, camera: Camera) -> Point3 | None:
    """World (x, y, z) of the box centre at the depth of the box's inner half; None without valid depth."""
    height, width = depth.shape
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    qw, qh = max(0.5, (x1 - x0) / 4), max(0.5, (y1 - y0) / 4)
    c0, c1 = int(np.clip(cx - qw, 0, width - 1)), int(np.clip(math.ceil(cx + qw), 1, width))
    r0, r1 = int(np.clip(cy - qh, 0, height - 1)), int(np.clip(math.ceil(cy + qh), 1, height))
    region = depth[r0 : max(r1, r0 + 1), c0 : max(c1, c0 + 1)]
    valid = region[np.isfinite(region) & (region > 0.05) & (region < 29.0)]
    if valid.size == 0:
        return None
    along = float(np.percentile(valid, DEPTH_QUANTILE))
    f = (height / 2) / math.tan(math.radians(camera.fov) / 2)
    u, v = (cx - width / 2) / f, (cy - height / 2) / f
    yaw, pitch = math.radians(pose.rotation), math.radians(pose.horizon)
    forward = np.array([math.sin(yaw) * math.cos(pitch), -math.sin(pitch), math.cos(yaw) * math.cos(pitch)])
    up = np.array([math.sin(yaw) * math.sin(pitch), math.cos(pitch), math.cos(yaw) * math.sin(pitch)])
    right = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    point = np.array([pose.x, camera.height, pose.z]) + along * (forward + u * right - v * up)
    return (round(float(point[0]), 3), round(float(point[1]), 3), round(float(point[2]), 3))
