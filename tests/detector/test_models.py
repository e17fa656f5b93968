"""The transformers backends end to end with tiny RANDOM models (no detector weights can be fetched here).

The models are built from their real configs with tiny sizes and saved with save_pretrained,
so loading, chunking, inference and box decoding take exactly the path real weights take; only
the scores are meaningless.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from detectortest import KITCHEN

from tapa_detector.config import DetectorConfig
from tapa_detector.service import Detector
from tapa_detector.tiny import build_tiny_model
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import to_image
from tapa_shared.plans import natural_name
from tapa_shared.schemas import DetectRequest
from tapatest import VENV_BIN, bus_env

ARCHES = ["owlvit", "owlv2", "grounding-dino"]


@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory) -> dict[str, str]:
    words = [natural_name(t) for t in KITCHEN]
    return {arch: str(build_tiny_model(arch, tmp_path_factory.mktemp(arch), words)) for arch in ARCHES}


def _frame(width=320, height=240) -> DetectRequest:
    rgb = np.random.default_rng(0).integers(0, 255, (height, width, 3), dtype=np.uint8)
    return DetectRequest(frame_id="f0", image=to_image(rgb), vocabulary=KITCHEN)


@pytest.mark.parametrize("arch", ARCHES)
def test_tiny_random_model_runs_end_to_end(tiny_models, arch):
    config = DetectorConfig(backend=arch, model_dir=tiny_models[arch], threshold=0.0, max_queries=5, embedding=False)
    detector = Detector(config)
    reply = detector.detect(_frame())
    assert reply.backend == arch
    assert reply.detections, "threshold 0 must keep boxes"
    for det in reply.detections:
        assert det.label in KITCHEN  # mapped back from the natural-word query
        assert det.raw_label == natural_name(det.label)
        x0, y0, x1, y1 = det.box
        assert 0 <= x0 <= x1 <= 320 and 0 <= y0 <= y1 <= 240
    assert len(reply.detections) <= config.max_detections


@pytest.mark.parametrize("arch", ARCHES)
def test_long_vocabularies_are_split_to_fit_the_text_length(tiny_models, arch):
    detector = Detector(DetectorConfig(backend=arch, model_dir=tiny_models[arch], max_queries=5, embedding=False))
    queries = [natural_name(t) for t in KITCHEN]
    chunks = detector.backend.chunks(queries)
    assert [q for c in chunks for q in c] == queries  # every query once, in order
    assert len(chunks) > 1
    if arch == "grounding-dino":
        tokenizer = detector.backend.processor.tokenizer
        for chunk in chunks:
            assert len(tokenizer(". ".join(chunk) + ".")["input_ids"]) <= detector.backend.text_len
    else:
        assert all(len(c) <= 5 for c in chunks)


def test_model_directory_problems_are_bad_model_errors(tiny_models, tmp_path):
    cases = {
        str(tmp_path / "missing"): "does not exist",
        str(tmp_path): "no config.json",
        tiny_models["owlvit"]: "holds a 'owlvit' model, backend owlv2 needs 'owlv2'",
    }
    (tmp_path / "notes.txt").write_text("not a model")
    for model_dir, why in cases.items():
        with pytest.raises(TapaError, match=why) as info:
            Detector(DetectorConfig(backend="owlv2", model_dir=model_dir))
        assert info.value.code == ErrorCode.BAD_MODEL
    with pytest.raises(TapaError, match="needs a model directory"):
        Detector(DetectorConfig(backend="owlvit"))


def test_cli_detect_on_an_image_file(tiny_models, tmp_path):
    from PIL import Image as PILImage

    PILImage.fromarray(np.full((64, 80, 3), 200, np.uint8)).save(tmp_path / "view.png")
    out = subprocess.run(
        [str(VENV_BIN / "tapa-detector"), "detect", str(tmp_path / "view.png"), "-w", "Fridge", "-w", "CounterTop",
         "--backend", "owlv2", "--model-dir", tiny_models["owlv2"], "--json"],
        capture_output=True, text=True, timeout=120, env={"TAPA_DETECTOR_THRESHOLD": "0", "PATH": str(VENV_BIN)},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    reply = json.loads(out.stdout)
    assert reply["backend"] == "owlv2" and {d["label"] for d in reply["detections"]} <= {"Fridge", "CounterTop"}


def test_serve_with_a_bad_model_dir_exits_1_with_a_clear_message(tmp_path, router_endpoint):
    args = ["serve", "--backend", "grounding-dino", "--model-dir", str(tmp_path / "nope")]
    env = bus_env(router_endpoint)  # the model loads once the replica is on the bus
    out = subprocess.run([str(VENV_BIN / "tapa-detector"), *args], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 1
    assert "does not exist" in out.stderr
    unknown = subprocess.run(
        [str(VENV_BIN / "tapa-detector"), "serve", "--backend", "yolo"], capture_output=True, text=True, timeout=60
    )
    assert unknown.returncode == 2 and "yolo" in unknown.stderr
    # The same from a variable (or a config file), which no click.Choice guards.
    from_env = subprocess.run(
        [str(VENV_BIN / "tapa-detector"), "serve"],
        capture_output=True, text=True, timeout=60, env=bus_env(router_endpoint, TAPA_DETECTOR_BACKEND="yolo"),
    )  # fmt: skip
    assert from_env.returncode == 2 and "unknown backend 'yolo'" in from_env.stderr
