"""Perception backends behind one interface: ``detect(frame, vocabulary) -> [RawDetection]``.

A backend reports what it saw in its own words (``RawDetection.label``); the service then maps
those words onto the request's vocabulary (``labels.LabelMapper``). Adding a backend means one
class with ``name`` and ``detect`` plus one branch in ``make_backend``. An ONNX detector (a model
file plus a label file, e.g. COCO-80 names) fits as is: its labels ("couch", "tv", "dining
table") are exactly what the mapper's synonym and embedding steps exist for.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from ..config import DetectorConfig
from ..frame import Frame

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels


@dataclass(frozen=True)
class RawDetection:
    label: str  # the backend's own word for it
    score: float
    box: Box


class Backend(Protocol):
    name: str  # goes into DetectReply.backend: "exact", "mask+noise", "owlv2", ...
    needs_mask: bool

    def detect(self, frame: Frame, vocabulary: Sequence[str]) -> list[RawDetection]: ...


def make_backend(config: DetectorConfig) -> Backend:
    """Build the configured backend; a bad model directory raises ``TapaError(bad_model)``."""
    if config.backend in ("exact", "noisy"):
        from .mask import MaskBackend, NoiseModel

        noise = NoiseModel.from_config(config) if config.backend == "noisy" else NoiseModel()
        return MaskBackend(min_area=config.min_area, noise=noise)
    if config.backend in ("owlvit", "owlv2", "grounding-dino"):
        from .hf import TransformersBackend

        return TransformersBackend(config)
    raise ValueError(f"unknown backend {config.backend!r}")
