"""Perception backends behind one interface: ``detect(frame, vocabulary) -> [RawDetection]``.

A backend reports what it saw in its own words (``RawDetection.label``); the service then maps
those words onto the request's vocabulary (``labels.LabelMapper``). Adding a backend means one
class with ``name`` and ``detect`` plus one branch in ``make_backend``. An ONNX detector (a model
file plus a label file, e.g. COCO-80 names) fits as is: its labels ("couch", "tv", "dining
table") are exactly what the mapper's synonym and embedding steps exist for.
"""

from __future__ import annotations

from ..config import DetectorConfig
from .base import Backend, RawDetection

__all__ = ["Backend", "RawDetection", "make_backend"]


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
