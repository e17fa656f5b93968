"""Open-vocabulary detectors from transformers: OWL-ViT, OWLv2 and Grounding DINO.

The model is loaded from a local directory (``model_dir``; nothing is downloaded) with
``AutoModelForZeroShotObjectDetection`` + ``AutoProcessor``. Text queries are the vocabulary
written naturally (CounterTop -> "counter top"). Long vocabularies are split into chunks that
fit the model's text length: OWL models take one short query per class (``max_queries`` per
forward pass), Grounding DINO one prompt "a. b. c." of at most ``max_text_len`` tokens.
Boxes are decoded here rather than by the processors' post-processing so that each chunk's
scores map back to the query that produced them.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.plans import natural_name

from ..config import DetectorConfig
from ..frame import Frame
from .base import RawDetection

log = logging.getLogger("tapa.detector.hf")

# backend name -> model_type in config.json
MODEL_TYPES = {"owlvit": "owlvit", "owlv2": "owlv2", "grounding-dino": "grounding-dino"}


def _bad_model(model_dir: Path, why: str) -> TapaError:
    return TapaError(ErrorCode.BAD_MODEL, f"model directory {model_dir} {why}", {"model_dir": str(model_dir)})


class TransformersBackend:
    needs_mask = False

    def __init__(self, config: DetectorConfig):
        if not config.model_dir:
            raise TapaError(ErrorCode.BAD_MODEL, f"backend {config.backend} needs a model directory (--model-dir)")
        model_dir = Path(config.model_dir)
        if not model_dir.is_dir():
            raise _bad_model(model_dir, "does not exist")
        if not (model_dir / "config.json").is_file():
            raise _bad_model(model_dir, "has no config.json: it is not a transformers model")
        import torch
        from transformers import AutoConfig, AutoModelForZeroShotObjectDetection, AutoProcessor

        want = MODEL_TYPES[config.backend]
        try:
            model_config = AutoConfig.from_pretrained(model_dir, local_files_only=True)
        except Exception as exc:
            raise _bad_model(model_dir, f"has an unreadable config.json: {exc}") from None
        if model_config.model_type != want:
            got = model_config.model_type
            raise _bad_model(model_dir, f"holds a {got!r} model, backend {config.backend} needs {want!r}")
        try:
            self.model = AutoModelForZeroShotObjectDetection.from_pretrained(model_dir, local_files_only=True)
            self.processor = AutoProcessor.from_pretrained(model_dir, local_files_only=True)
        except Exception as exc:
            raise _bad_model(model_dir, f"could not be loaded as a detector with its processor: {exc}") from None
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        self._torch = torch
        self.model.to(config.device).eval()
        self.device = config.device
        self.kind = config.backend
        self.name = config.backend
        self.threshold = config.threshold
        self.nms_iou = config.nms_iou
        self.max_detections = config.max_detections
        self.max_queries = config.max_queries
        self._lock = threading.Lock()  # one forward pass at a time; torch uses the cores itself
        text_config = model_config.text_config
        if self.kind == "grounding-dino":
            self.text_len = int(model_config.max_text_len)
        else:
            self.text_len = int(text_config.max_position_embeddings)
        log.info("%s model loaded from %s (text length %d)", self.kind, model_dir, self.text_len)

    # --- chunking ----------------------------------------------------------------------

    def chunks(self, queries: Sequence[str]) -> list[list[str]]:
        """Split queries into groups that fit one forward pass."""
        if self.kind != "grounding-dino":
            return [list(queries[i : i + self.max_queries]) for i in range(0, len(queries), self.max_queries)]
        tokenizer = self.processor.tokenizer
        budget = self.text_len - 2  # [CLS] ... [SEP]
        groups: list[list[str]] = [[]]
        used = 0
        for query in queries:
            cost = len(tokenizer(query, add_special_tokens=False)["input_ids"]) + 1  # + "."
            if cost > budget:
                raise TapaError(ErrorCode.INVALID, f"query {query!r} alone is longer than the model's text length")
            if used + cost > budget and groups[-1]:
                groups.append([])
                used = 0
            groups[-1].append(query)
            used += cost
        return groups

    # --- inference ---------------------------------------------------------------------

    def detect(self, frame: Frame, vocabulary: Sequence[str]) -> list[RawDetection]:
        from PIL import Image as PILImage

        queries = list(dict.fromkeys(natural_name(t) for t in vocabulary))
        image = PILImage.fromarray(np.ascontiguousarray(frame.rgb))
        found: list[RawDetection] = []
        with self._lock, self._torch.no_grad():
            for chunk in self.chunks(queries):
                if self.kind == "grounding-dino":
                    scores, boxes = self._grounding_dino(image, chunk)
                else:
                    scores, boxes = self._owl(image, chunk)
                found.extend(self._decode(scores, boxes, chunk, frame.width, frame.height))
        found = _nms(found, self.nms_iou)
        found.sort(key=lambda d: -d.score)
        return found[: self.max_detections]

    def _owl(self, image, chunk: list[str]):
        inputs = self.processor(
            text=[chunk],
            images=image,
            return_tensors="pt",
            padding="max_length",
            truncation=True,
            max_length=self.text_len,
        ).to(self.device)
        out = self.model(**inputs)
        scores = out.logits[0].sigmoid().cpu().numpy()  # patches × queries
        boxes = out.pred_boxes[0].cpu().numpy()  # cx, cy, w, h normalised
        return scores, boxes

    def _grounding_dino(self, image, chunk: list[str]):
        text = ". ".join(chunk) + "."
        inputs = self.processor(images=image, text=text, return_tensors="pt").to(self.device)
        out = self.model(**inputs)
        token_scores = out.logits[0].sigmoid().cpu().numpy()  # queries × text tokens
        spans = _phrase_tokens(self.processor.tokenizer, text, chunk)
        n_tokens = token_scores.shape[1]
        scores = np.stack(
            [token_scores[:, [t for t in span if t < n_tokens]].max(axis=1) for span in spans], axis=1
        )  # a phrase scores as its best token
        return scores, out.pred_boxes[0].cpu().numpy()

    def _decode(self, scores: np.ndarray, boxes: np.ndarray, chunk: list[str], width: int, height: int):
        best = scores.argmax(axis=1)
        best_score = scores[np.arange(len(best)), best]
        # OWLv2 pads the image to a square at the bottom/right: its boxes are relative to that square.
        sx, sy = (max(width, height),) * 2 if self.kind == "owlv2" else (width, height)
        out = []
        for i in np.nonzero(best_score >= self.threshold)[0]:
            cx, cy, w, h = boxes[i]
            box = (
                float(np.clip((cx - w / 2) * sx, 0, width)),
                float(np.clip((cy - h / 2) * sy, 0, height)),
                float(np.clip((cx + w / 2) * sx, 0, width)),
                float(np.clip((cy + h / 2) * sy, 0, height)),
            )
            out.append(RawDetection(chunk[int(best[i])], round(float(best_score[i]), 4), box))
        return out


def _phrase_tokens(tokenizer, text: str, phrases: list[str]) -> list[list[int]]:
    """Token positions of each phrase in ``text`` (joined by ". "), from the tokenizer's offsets."""
    offsets = tokenizer(text, return_offsets_mapping=True)["offset_mapping"]
    spans, start = [], 0
    for phrase in phrases:
        begin = text.index(phrase, start)
        end = begin + len(phrase)
        start = end
        tokens = [i for i, (a, b) in enumerate(offsets) if b > a and a < end and b > begin]
        spans.append(tokens or [0])
    return spans


def _iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _nms(found: list[RawDetection], iou: float) -> list[RawDetection]:
    """Greedy non-maximum suppression per label."""
    kept: list[RawDetection] = []
    for det in sorted(found, key=lambda d: -d.score):
        if all(k.label != det.label or _iou(k.box, det.box) < iou for k in kept):
            kept.append(det)
    return kept
