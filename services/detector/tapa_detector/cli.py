"""``tapa-detector``: serve a detector replica on the bus, or try a backend on an image file."""

from __future__ import annotations

import json

import click

from tapa_shared.cli import fail, load_config, run, service_options
from tapa_shared.errors import TapaError

from .config import BACKENDS, MODEL_BACKENDS, DetectorConfig
from .service import Detector, build

_CONTEXT = {"help_option_names": ["-h", "--help"]}


@click.group(context_settings=_CONTEXT)
def main() -> None:
    """TaPA detector: labelled boxes for frames, from the simulator's masks or an open-vocabulary model."""


@main.command()
@service_options
@click.option("--backend", type=click.Choice(BACKENDS), help="exact/noisy read the sim's masks (default exact).")
@click.option("--model-dir", type=click.Path(file_okay=False), help="Local transformers model (model backends).")
def serve(**options) -> None:
    """Serve tapa/detector/<id>/detect until SIGTERM; scale by starting more replicas."""
    run("detector", DetectorConfig, build, **options)


@main.command()
@click.argument("image", type=click.Path(exists=True, dir_okay=False))
@click.option("--vocabulary", "-w", multiple=True, required=True, help="AI2-THOR type to look for (repeatable).")
@click.option("--backend", type=click.Choice(MODEL_BACKENDS), required=True)
@click.option("--model-dir", type=click.Path(file_okay=False), required=True)
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config ([detector]).")
@click.option("--json", "as_json", is_flag=True, help="Print the DetectReply as JSON.")
def detect(image, vocabulary, backend, model_dir, config_path, as_json) -> None:
    """Run a model backend on one image file (no bus): a quick check of a model directory."""
    import numpy as np
    from PIL import Image as PILImage

    from tapa_shared import codec
    from tapa_shared.images import to_image
    from tapa_shared.schemas import DetectRequest

    config = load_config(DetectorConfig, "detector", config_path, backend=backend, model_dir=model_dir)
    try:
        rgb = np.asarray(PILImage.open(image).convert("RGB"))
        detector = Detector(config)
        reply = detector.detect(DetectRequest(frame_id=image, image=to_image(rgb), vocabulary=list(vocabulary)))
    except TapaError as exc:
        fail(exc)
    if as_json:
        click.echo(json.dumps(json.loads(codec.encode(reply, "json")), indent=2))
        return
    for det in reply.detections:
        x0, y0, x1, y1 = det.box
        click.echo(f"{det.label:<20} {det.score:.3f}  [{x0:.0f}, {y0:.0f}, {x1:.0f}, {y1:.0f}]  ({det.raw_label})")


@main.command("make-tiny-model")
@click.argument("arch", type=click.Choice(MODEL_BACKENDS))
@click.argument("out", type=click.Path(file_okay=False))
@click.option("--seed", default=0, show_default=True)
def make_tiny_model(arch, out, seed) -> None:
    """Write a tiny RANDOM detector of ARCH to OUT (for testing the model code path without weights)."""
    from .tiny import build_tiny_model

    click.echo(str(build_tiny_model(arch, out, seed=seed)))


if __name__ == "__main__":
    main()
