"""Inspection output: saved views, and a contact sheet (thumbnails with boxes + the map with poses)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
from PIL import Image as PILImage
from PIL import ImageDraw

from tapa_shared.images import from_image
from tapa_shared.schemas import Detection, Pose

MAX_THUMBS = 96
THUMB_W = 160


def draw_boxes(rgb: np.ndarray, detections: list[Detection]) -> PILImage.Image:
    image = PILImage.fromarray(np.ascontiguousarray(rgb[:, :, :3]))
    draw = ImageDraw.Draw(image)
    for det in detections:
        x0, y0, x1, y1 = det.box
        draw.rectangle((x0, y0, max(x0, x1 - 1), max(y0, y1 - 1)), outline=(255, 230, 0), width=1)
        draw.text((x0 + 2, y0 + 1), f"{det.label} {det.score:.2f}", fill=(255, 230, 0))
    return image


class ViewSaver:
    """Writes view_<index>.png (the RGB as the detector got it) and views.json (pose + detections)."""

    def __init__(self, directory: str | Path):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.records: list[dict] = []

    def add(self, view) -> None:
        rgb = from_image(view.frame.rgb)
        PILImage.fromarray(np.ascontiguousarray(rgb[:, :, :3])).save(self.dir / f"view_{view.index:05d}.png")
        self.records.append(
            {
                "index": view.index,
                "file": f"view_{view.index:05d}.png",
                "point": view.point,
                "pose": {
                    "x": view.pose.x,
                    "z": view.pose.z,
                    "rotation": view.pose.rotation,
                    "horizon": view.pose.horizon,
                },
                "replica": view.replica,
                "detections": [
                    {"label": d.label, "raw_label": d.raw_label, "score": d.score, "box": list(d.box)}
                    for d in view.detect.detections
                ],
            }
        )

    def close(self) -> None:
        self.records.sort(key=lambda r: r["index"])
        (self.dir / "views.json").write_text(json.dumps(self.records, indent=1))


class Thumbnails:
    """Keeps a small annotated copy of each view for the contact sheet."""

    def __init__(self) -> None:
        self.items: dict[int, PILImage.Image] = {}

    def add(self, view) -> None:
        image = draw_boxes(from_image(view.frame.rgb), view.detect.detections)
        height = max(1, round(image.height * THUMB_W / image.width))
        self.items[view.index] = image.resize((THUMB_W, height))

    def mosaic(self, per_row: int) -> tuple[PILImage.Image, int]:
        """Thumbnails in index order, ``per_row`` across (at most MAX_THUMBS, evenly spread)."""
        indices = sorted(self.items)
        if len(indices) > MAX_THUMBS:
            picks = np.linspace(0, len(indices) - 1, MAX_THUMBS).round().astype(int)
            indices = [indices[i] for i in sorted(set(picks.tolist()))]
        per_row = max(1, min(per_row, len(indices)))
        w, h = THUMB_W, self.items[indices[0]].height
        rows = math.ceil(len(indices) / per_row)
        sheet = PILImage.new("RGB", (per_row * (w + 4) + 4, rows * (h + 16) + 4), (255, 255, 255))
        draw = ImageDraw.Draw(sheet)
        for n, index in enumerate(indices):
            x, y = 4 + (n % per_row) * (w + 4), 4 + (n // per_row) * (h + 16)
            sheet.paste(self.items[index], (x, y + 12))
            draw.text((x, y), f"#{index}", fill=(0, 0, 0))
        return sheet, len(indices)


def draw_map(reachable: list[tuple[float, float]], points: list[tuple[float, float]], poses: list[Pose], ax) -> None:
    """Our own top-down plot: reachable points, standing points, a short arrow per view direction."""
    if reachable:
        r = np.asarray(reachable)
        ax.scatter(r[:, 0], r[:, 1], s=4, c="#bbbbbb", label="reachable")
    if points:
        p = np.asarray(points)
        ax.scatter(p[:, 0], p[:, 1], s=40, c="#d62728", marker="o", label="standing points", zorder=3)
    for pose in poses:
        # AI2-THOR yaw: 0 looks along +z, 90 along +x.
        yaw = math.radians(pose.rotation)
        ax.arrow(
            pose.x,
            pose.z,
            0.25 * math.sin(yaw),
            0.25 * math.cos(yaw),
            width=0.005,
            head_width=0.06,
            color="#1f77b4",
            length_includes_head=True,
            zorder=4,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.legend(loc="upper right", fontsize=7)


def contact_sheet(
    path: str | Path,
    title: str,
    thumbs: Thumbnails,
    per_row: int,
    total_views: int,
    map_png: bytes | None,
    reachable: list[tuple[float, float]],
    points: list[tuple[float, float]],
    poses: list[Pose],
) -> None:
    """One PNG: the views (with detections boxed) on the left, the map on the right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mosaic, shown = thumbs.mosaic(per_row)
    fig, (left, right) = plt.subplots(1, 2, figsize=(16, 8), gridspec_kw={"width_ratios": [1.6, 1]})
    left.imshow(np.asarray(mosaic))
    left.set_axis_off()
    left.set_title(
        f"{title}: {total_views} views" + (f" (showing {shown})" if shown < total_views else ""), fontsize=10
    )
    if map_png:
        right.imshow(np.asarray(PILImage.open(io.BytesIO(map_png)).convert("RGB")))
        right.set_axis_off()
        right.set_title("map (simulator)", fontsize=10)
    else:
        draw_map(reachable, points, poses, right)
        right.set_title("map: reachable points, standing points, view directions", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
