"""Pictures from plain data: a top-down map of a scene and PNG encoding of rendered views.

Everything here takes plain Python data (dicts, lists, arrays), not simulator objects, so a
map can be drawn from what travels on the bus; ``geometry.plan_data`` builds that data for a scene.
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display here, and never one in a container

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from PIL import Image  # noqa: E402


def type_colour(object_type: str) -> tuple[float, float, float]:
    """A stable colour per AI2-THOR object type (the same in maps and rendered views)."""
    h = hashlib.sha1(object_type.encode()).digest()
    hue, sat, val = h[0] / 255.0, 0.35 + 0.45 * h[1] / 255.0, 0.55 + 0.4 * h[2] / 255.0
    i = int(hue * 6) % 6
    f = hue * 6 - int(hue * 6)
    p, q, t = val * (1 - sat), val * (1 - f * sat), val * (1 - (1 - f) * sat)
    return [(val, t, p), (q, val, p), (p, val, t), (p, q, val), (t, p, val), (val, p, q)][i]


def draw_map(
    *,
    title: str,
    room: dict[str, float],
    objects: Sequence[dict[str, Any]],
    reachable: Sequence[Sequence[float]] = (),
    poses: Sequence[dict[str, float]] = (),
    start: Sequence[float] | None = None,
    size_px: int = 900,
) -> bytes:
    """PNG bytes of a top-down plan (x to the right, z up, as AI2-THOR's top view).

    ``room``: min_x, max_x, min_z, max_z. ``objects``: one dict per box with ``id``, ``type``,
    ``min`` (x, z), ``max`` (x, z) and ``blocks`` (drawn filled). ``reachable``: (x, z) points. ``poses``:
    dicts with x, z and optional rotation (degrees, 0 = +z, 90 = +x), drawn as arrows.
    """
    w, h = room["max_x"] - room["min_x"], room["max_z"] - room["min_z"]
    scale = max(w, h) + 1.0
    dpi = 100
    fig, ax = plt.subplots(figsize=(size_px / dpi * (w + 1) / scale + 0.01, size_px / dpi * (h + 1) / scale + 0.4))
    try:
        ax.add_patch(
            Rectangle(
                (room["min_x"], room["min_z"]), w, h, facecolor="#efe6d8", edgecolor="#333333", linewidth=3, zorder=0
            )
        )
        # Big objects first so that small ones stay visible on top of them; an object drawn as
        # several parts (a split counter) is labelled once, on its largest part.
        labelled: set[str] = set()
        for obj in sorted(objects, key=lambda o: -(o["max"][0] - o["min"][0]) * (o["max"][1] - o["min"][1])):
            (x0, z0), (x1, z1) = obj["min"], obj["max"]
            colour = type_colour(obj["type"])
            ax.add_patch(
                Rectangle(
                    (x0, z0),
                    x1 - x0,
                    z1 - z0,
                    facecolor=colour if obj.get("blocks") else "none",
                    edgecolor=np.array(colour) * 0.6,
                    alpha=0.75,
                    linewidth=0.8,
                    zorder=1,
                )
            )
            if obj.get("id") in labelled:
                continue
            labelled.add(obj.get("id"))
            ax.text(
                (x0 + x1) / 2,
                (z0 + z1) / 2,
                obj["type"],
                fontsize=5 if obj.get("blocks") else 4,
                ha="center",
                va="center",
                color="#222222" if obj.get("blocks") else "#555555",
                zorder=3,
                clip_on=True,
            )
        if len(reachable):
            pts = np.asarray(reachable, dtype=float).reshape(-1, 2)
            ax.scatter(pts[:, 0], pts[:, 1], s=6, color="#1f77b4", zorder=2, label=f"reachable ({len(pts)})")
        if start is not None:
            ax.scatter([start[0]], [start[1]], s=50, marker="*", color="#2ca02c", zorder=4, label="start")
        if poses:
            xs = [p["x"] for p in poses]
            zs = [p["z"] for p in poses]
            rot = np.radians([p.get("rotation", 0.0) for p in poses])
            ax.scatter(xs, zs, s=25, color="#d62728", zorder=5, label=f"poses ({len(poses)})")
            ax.quiver(xs, zs, np.sin(rot), np.cos(rot), color="#d62728", scale=25, width=0.004, zorder=5)
        ax.set_xlim(room["min_x"] - 0.5, room["max_x"] + 0.5)
        ax.set_ylim(room["min_z"] - 0.5, room["max_z"] + 0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_title(title, fontsize=9)
        if len(reachable) or poses or start is not None:
            ax.legend(loc="upper right", fontsize=6, framealpha=0.8)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    finally:
        plt.close(fig)


def png_bytes(array: np.ndarray) -> bytes:
    """PNG bytes of an H×W×3 uint8 image."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buf, format="PNG")
    return buf.getvalue()
