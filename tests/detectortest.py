"""Frames and requests for the detector tests (importable as ``detectortest``)."""

from __future__ import annotations

import numpy as np

from tapa_shared.images import to_image
from tapa_shared.schemas import DetectRequest

KITCHEN = ["CounterTop", "Fridge", "Mug", "Cup", "Apple", "Tomato", "Sink", "Pot", "Pan", "Chair", "Stool", "Bowl"]


def synthetic(
    objects: list[tuple[str, tuple[int, int, int, int]]], width: int = 320, height: int = 240, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
    """Rectangles ``(type, (x0, y0, x1, y1))`` painted in order (later ones occlude earlier ones)."""
    rng = np.random.default_rng(seed)
    rgb = np.full((height, width, 3), 128, np.uint8)
    mask = np.full((height, width), -1, np.int32)
    instances = {}
    for i, (kind, (x0, y0, x1, y1)) in enumerate(objects):
        rgb[y0:y1, x0:x1] = rng.integers(0, 255, 3)
        mask[y0:y1, x0:x1] = i
        instances[i] = f"{kind}|+0{i}.00|+00.90|-00.50"
    return rgb, mask, instances


def request(
    frame_id: str = "f0",
    objects=(("Fridge", (10, 10, 120, 200)), ("Mug", (200, 150, 215, 165)), ("Apple", (300, 5, 302, 7))),
    vocabulary=KITCHEN,
    seed: int = 0,
    **kw,
) -> DetectRequest:
    rgb, mask, instances = synthetic(list(objects), **kw)
    return DetectRequest(
        frame_id=frame_id,
        image=to_image(rgb),
        mask=to_image(mask),
        instances=instances,
        vocabulary=list(vocabulary),
        room="Kitchen",
        seed=seed,
    )
