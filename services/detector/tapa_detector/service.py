"""The detector replica: ``keys.DETECTOR_DETECT`` on its own key answers a DetectRequest with labelled boxes."""

from __future__ import annotations

import logging
import time

from tapa_shared import keys
from tapa_shared.bus import Service
from tapa_shared.schemas import Detection, DetectReply, DetectRequest

from .backends import Backend, make_backend
from .config import DetectorConfig
from .frame import decode_frame
from .labels import LabelMapper

log = logging.getLogger("tapa.detector")


class Detector:
    """Backend + label mapping: the part of the service that has nothing to do with the bus."""

    def __init__(self, config: DetectorConfig, backend: Backend | None = None, replica: str = "local"):
        self.config = config
        self.backend = backend or make_backend(config)
        self.replica = replica
        self.mapper = LabelMapper(config.embedding, config.embedding_model_dir, config.embedding_threshold)

    def detect(self, request: DetectRequest) -> DetectReply:
        started = time.perf_counter()
        frame = decode_frame(request, self.config.min_side)
        decoded = time.perf_counter()
        raw = self.backend.detect(frame, request.vocabulary)
        detected = time.perf_counter()
        detections = []
        for det in raw:
            label = self.mapper.map(det.label, request.vocabulary)
            if label is None:
                log.debug("frame %s: %r maps to no vocabulary type, dropped", frame.frame_id, det.label)
                continue
            detections.append(Detection(label=label, score=det.score, box=det.box, raw_label=det.label))
        done = time.perf_counter()
        return DetectReply(
            frame_id=request.frame_id,
            replica=self.replica,
            backend=self.backend.name,
            detections=detections,
            timings={
                "decode_s": decoded - started,
                "detect_s": detected - decoded,
                "map_s": done - detected,
                "total_s": done - started,
            },
        )


def build(service: Service, config: DetectorConfig) -> None:
    """Load the backend (TapaError on a bad model) and serve this replica's ``DETECTOR_DETECT`` key."""
    detector = Detector(config, replica=service.instance)
    service.serve(keys.DETECTOR_DETECT, detector.detect, workers=config.workers, queue_size=config.queue_size)
    log.info("detector %s: backend %s", service.instance, detector.backend.name)
