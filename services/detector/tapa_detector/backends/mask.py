"""Perception from the simulator's instance mask, exact or with a seeded error model.

An instance is *visible* when it covers at least ``min_area`` of the image. With every error
rate at 0 the backend is exact perception and calls itself ``exact``; otherwise ``mask+noise``.

Error model (all draws from ``numpy.random.default_rng(frame.seed)``, so a frame gives the
same detections whichever replica handles it):

* score of a visible instance covering share ``a`` of the image:
  ``0.5 + 0.45 * (1 - exp(-a / small_area))`` (+ N(0, score_noise) when noisy), so large
  objects score near 0.95 and tiny ones near 0.5;
* miss probability ``miss_floor + miss_small * exp(-(a - min_area) / small_area)
  + miss_occluded * (1 - fill)`` where ``fill`` is pixels / box area (a fragmented silhouette
  is an occluded one): small and occluded objects are missed more;
* label noise: with probability ``label_noise`` a detection carries a confusable type's label
  (``CONFUSABLE`` groups, else any vocabulary type) at 0.7 of its score;
* false positives: ``Poisson(fp_rate)`` per image, labelled with a confusable type of something
  in view (half of the time) or any vocabulary type not in view, scored ``Beta(2, 5)`` (mean
  0.29: hallucinations are usually, not always, less confident), with a random box.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError

from ..config import DetectorConfig
from ..frame import Frame
from .base import RawDetection

# Types a detector plausibly mistakes for each other (AI2-THOR names).
CONFUSABLE: tuple[tuple[str, ...], ...] = (
    ("Cup", "Mug"),
    ("Pot", "Pan", "Kettle"),
    ("Bowl", "Plate"),
    ("Knife", "ButterKnife"),
    ("Fork", "Spoon", "Spatula", "Ladle"),
    ("Sofa", "ArmChair", "Ottoman"),
    ("Chair", "Stool", "Footstool"),
    ("DiningTable", "CoffeeTable", "SideTable", "Desk", "CounterTop", "TVStand"),
    ("Dresser", "Drawer", "Cabinet", "Shelf", "ShelvingUnit"),
    ("Television", "Laptop", "Desktop"),
    ("Pillow", "Cloth", "TeddyBear"),
    ("Towel", "HandTowel", "Cloth"),
    ("TowelHolder", "HandTowelHolder", "ToiletPaperHanger"),
    ("FloorLamp", "DeskLamp"),
    ("Bottle", "WineBottle", "SprayBottle", "SoapBottle"),
    ("Book", "Newspaper", "CD"),
    ("CellPhone", "RemoteControl", "CreditCard", "KeyChain"),
    ("Pencil", "Pen"),
    ("Apple", "Tomato", "Potato", "Egg"),
    ("SaltShaker", "PepperShaker"),
    ("Sink", "SinkBasin", "Bathtub", "BathtubBasin"),
    ("GarbageCan", "Box", "LaundryHamper"),
    ("Statue", "Vase", "Candle", "RoomDecor", "TableTopDecor"),
    ("Painting", "Mirror", "Poster", "Window"),
    ("StoveBurner", "StoveKnob"),
    ("Blinds", "Curtains", "ShowerCurtain"),
    ("AlarmClock", "Watch"),
    ("ShowerDoor", "ShowerGlass"),
    ("Toaster", "CoffeeMachine", "Microwave"),
)
_GROUPS: dict[str, tuple[str, ...]] = {t: g for g in CONFUSABLE for t in g}


@dataclass(frozen=True)
class NoiseModel:
    miss_floor: float = 0.0
    miss_small: float = 0.0
    small_area: float = 0.004
    miss_occluded: float = 0.0
    fp_rate: float = 0.0
    label_noise: float = 0.0
    score_noise: float = 0.0

    @classmethod
    def from_config(cls, c: DetectorConfig) -> NoiseModel:
        return cls(**{f.name: getattr(c, f.name) for f in fields(cls)})  # the config's fields of the same names

    @property
    def exact(self) -> bool:
        rates = (self.miss_floor, self.miss_small, self.miss_occluded, self.fp_rate, self.label_noise, self.score_noise)
        return all(r == 0 for r in rates)


@dataclass(frozen=True)
class Instance:
    object_type: str
    pixels: int
    box: tuple[float, float, float, float]

    def fill(self) -> float:
        x0, y0, x1, y1 = self.box
        return self.pixels / max(1.0, (x1 - x0) * (y1 - y0))


def object_type(object_id: str) -> str:
    """``"CounterTop|+00.79|+00.92|-00.11"`` -> ``"CounterTop"``."""
    return object_id.split("|", 1)[0]


def instances_in(mask: np.ndarray, instances: dict[int, str]) -> list[Instance]:
    """Pixel count and box of every known instance index in ``mask`` (indices not in ``instances`` are ignored)."""
    ys, xs = np.nonzero(mask >= 0)
    if ys.size == 0:
        return []
    ids, inverse, counts = np.unique(mask[ys, xs], return_inverse=True, return_counts=True)
    x0 = np.full(ids.size, np.iinfo(np.int64).max)
    y0 = x0.copy()
    x1 = np.full(ids.size, -1)
    y1 = x1.copy()
    np.minimum.at(x0, inverse, xs)
    np.minimum.at(y0, inverse, ys)
    np.maximum.at(x1, inverse, xs)
    np.maximum.at(y1, inverse, ys)
    found = []
    for i, index in enumerate(ids.tolist()):
        if index in instances:
            box = (float(x0[i]), float(y0[i]), float(x1[i] + 1), float(y1[i] + 1))
            found.append(Instance(object_type(instances[index]), int(counts[i]), box))
    return found


class MaskBackend:
    needs_mask = True

    def __init__(self, min_area: float = 0.0005, noise: NoiseModel | None = None):
        self.min_area = min_area
        self.noise = noise or NoiseModel()
        self.name = "exact" if self.noise.exact else "mask+noise"

    def _score(self, area: float) -> float:
        return 0.5 + 0.45 * (1.0 - math.exp(-area / self.noise.small_area))

    def detect(self, frame: Frame, vocabulary: Sequence[str]) -> list[RawDetection]:
        if frame.mask is None:
            raise TapaError(
                ErrorCode.INVALID,
                f"backend {self.name} reads the simulator's instance mask: frame {frame.frame_id!r} has none "
                "(request the frame with include=['rgb', 'mask'] and pass mask and instances)",
            )
        total = float(frame.width * frame.height)
        seen = [i for i in instances_in(frame.mask, frame.instances) if i.pixels / total >= self.min_area]
        if self.noise.exact:
            return [RawDetection(i.object_type, round(self._score(i.pixels / total), 4), i.box) for i in seen]
        return self._noisy(frame, seen, total, vocabulary)

    def _noisy(self, frame: Frame, seen: list[Instance], total: float, vocabulary: Sequence[str]) -> list[RawDetection]:
        n = self.noise
        rng = np.random.default_rng(frame.seed)
        vocab = sorted(set(vocabulary))
        present = {i.object_type for i in seen}
        out: list[RawDetection] = []
        for inst in seen:
            area = inst.pixels / total
            p_miss = n.miss_floor + n.miss_small * math.exp(-(area - self.min_area) / n.small_area)
            p_miss = min(1.0, p_miss + n.miss_occluded * (1.0 - inst.fill()))
            miss, relabel, jitter = rng.random(), rng.random(), rng.normal(0.0, n.score_noise or 1e-9)
            if miss < p_miss:
                continue
            score = float(np.clip(self._score(area) + jitter, 0.05, 0.99))
            label = inst.object_type
            if relabel < n.label_noise:
                label, score = _confusable(label, vocab, rng), score * 0.7
            out.append(RawDetection(label, round(score, 4), inst.box))
        for _ in range(int(rng.poisson(n.fp_rate))):
            anchor = sorted(present)[int(rng.integers(len(present)))] if present and rng.random() < 0.5 else None
            absent = [t for t in vocab if t not in present] or vocab
            label = _confusable(anchor, vocab, rng) if anchor else absent[int(rng.integers(len(absent)))]
            out.append(RawDetection(label, round(float(max(0.01, rng.beta(2.0, 5.0))), 4), _random_box(frame, rng)))
        return out


def _confusable(object_type: str, vocab: list[str], rng: np.random.Generator) -> str:
    """A type of the same confusion group that is in the vocabulary, else any other vocabulary type."""
    group = [t for t in _GROUPS.get(object_type, ()) if t != object_type and t in vocab]
    pool = group or [t for t in vocab if t != object_type] or vocab
    return pool[int(rng.integers(len(pool)))]


def _random_box(frame: Frame, rng: np.random.Generator) -> tuple[float, float, float, float]:
    w, h = frame.width * rng.uniform(0.05, 0.3), frame.height * rng.uniform(0.05, 0.3)
    x0, y0 = rng.uniform(0, frame.width - w), rng.uniform(0, frame.height - h)
    return (round(float(x0), 1), round(float(y0), 1), round(float(x0 + w), 1), round(float(y0 + h), 1))
