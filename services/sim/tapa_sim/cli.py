"""``tapa-sim``: run the simulator service, list scenes, draw maps, render views."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import click
import msgspec

from tapa_shared.cli import fail, load_config, run, service_options
from tapa_shared.errors import TapaError
from tapa_shared.schemas import Pose

from .config import SimConfig

if TYPE_CHECKING:
    from .backends import Backend


def _config_option(f):
    return click.option(
        "--config", "config_path", type=click.Path(dir_okay=False), help="TOML config file ([sim] and [bus])."
    )(f)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """The TaPA simulator: the 120 iTHOR floor plans, rendered on the CPU, over Zenoh."""


@main.command()
@service_options
def serve(**options) -> None:
    """Serve scenes, vocabulary, reachable positions, frames, ground truth and maps on the bus."""
    from .service import build  # the renderer loads for the commands that render, never for `scenes`

    run("sim", SimConfig, build, **options)


@contextlib.contextmanager
def _backend(config_path: str | None) -> Iterator[Backend]:
    """The backend ``[sim]`` names, closed afterwards; its errors exit 1 with a sentence."""
    from .backends import make_backend

    try:
        backend = make_backend(load_config(SimConfig, "sim", config_path))
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    try:
        yield backend
    except TapaError as exc:
        fail(exc)
    finally:
        backend.close()


@main.command()
@_config_option
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list of {scene, room}.")
def scenes(config_path: str | None, as_json: bool) -> None:
    """List the 120 scenes with their room types."""
    from .metadata import catalog

    cfg = load_config(SimConfig, "sim", config_path)
    rows = [{"scene": s.name, "room": s.room} for s in catalog(cfg.cache_dir).scenes.values()]
    if as_json:
        click.echo(json.dumps(rows))
    else:
        for row in rows:
            click.echo(f"{row['scene']}\t{row['room']}")


def _load_poses(path: str | None) -> list[dict]:
    if not path:
        return []
    try:
        poses = json.loads(Path(path).read_text())
        if not isinstance(poses, list):
            raise ValueError("the file must hold a JSON list")
        return [{"x": float(p["x"]), "z": float(p["z"]), "rotation": float(p.get("rotation", 0.0))} for p in poses]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        msg = f"{path}: expected a JSON list of {{x, z, rotation}}: {exc}"
        raise click.BadParameter(msg, param_hint="--poses") from None


@main.command(name="map")
@click.argument("scene")
@_config_option
@click.option("--grid", type=float, default=0.75, show_default=True, help="Grid of the reachable points drawn.")
@click.option("--no-reachable", is_flag=True, help="Do not draw reachable points.")
@click.option("--poses", "poses_path", type=click.Path(dir_okay=False), help="JSON list of {x, z, rotation}.")
@click.option("--size", type=click.IntRange(200, 4096), default=900, show_default=True, help="Picture size (px).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True, help="PNG file to write.")
def map_(
    scene: str, config_path: str | None, grid: float, no_reachable: bool, poses_path: str | None, size: int, output: str
) -> None:
    """Draw the top-down plan of SCENE: objects labelled, reachable points, optional poses."""
    from .drawing import draw_map

    poses = _load_poses(poses_path)
    with _backend(config_path) as backend:
        reachable = [] if no_reachable else backend.reachable(scene, grid)[0]
        png = draw_map(**backend.plan(scene), reachable=reachable, poses=poses, size_px=size)
    Path(output).write_bytes(png)
    click.echo(f"wrote {output} ({len(reachable)} reachable points, {len(poses)} poses)", err=True)


@main.command()
@click.argument("scene")
@_config_option
@click.option("--x", type=float, help="Agent x (default: the scene's start).")
@click.option("--z", type=float, help="Agent z (default: the scene's start).")
@click.option("--rotation", type=float, default=0.0, show_default=True, help="Yaw in degrees (0 looks along +z).")
@click.option("--horizon", type=float, default=30.0, show_default=True, help="Pitch in degrees, positive down.")
@click.option("--width", type=int, default=640, show_default=True)
@click.option("--height", type=int, default=480, show_default=True)
@click.option("--fov", type=float, default=90.0, show_default=True, help="Vertical field of view (degrees).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True, help="PNG file to write.")
@click.option("--json", "as_json", is_flag=True, help="Print the pose and visible objects as JSON.")
def render(
    scene: str,
    config_path: str | None,
    x: float | None,
    z: float | None,
    rotation: float,
    horizon: float,
    width: int,
    height: int,
    fov: float,
    output: str,
    as_json: bool,
) -> None:
    """Render the view of SCENE from a pose into a PNG (the visible objects go to stdout)."""
    from .drawing import png_bytes
    from .frames import View

    with _backend(config_path) as backend:
        start = backend.reachable(scene, 0.25)[1]
        pose = Pose(x=start.x if x is None else x, z=start.z if z is None else z, rotation=rotation, horizon=horizon)
        frame = backend.frame(scene, pose, View(width, height, fov))
    Path(output).write_bytes(png_bytes(frame.rgb))
    if as_json:
        click.echo(json.dumps({"scene": scene, "pose": msgspec.structs.asdict(pose), "visible": frame.visible}))
    else:
        click.echo(f"wrote {output}; visible: {', '.join(frame.visible) or '(nothing)'}", err=True)


if __name__ == "__main__":
    sys.exit(main())
