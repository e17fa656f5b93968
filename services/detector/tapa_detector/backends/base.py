"""What every perception backend is: ``detect(frame, vocabulary) -> [RawDetection]``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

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
