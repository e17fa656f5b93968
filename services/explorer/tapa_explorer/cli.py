"""``tapa-explorer``: serve explorations on the bus, or run one from the command line."""

from __future__ import annotations

import json
import sys

import click

from tapa_shared.bus import setup_logging
from tapa_shared.cli import load_config
from tapa_shared.config import BusConfig
from tapa_shared.errors import TapaError

from .config import ExplorerConfig

_CONTEXT = {"help_option_names": ["-h", "--help"]}


def _configs(config_path: str | None, **overrides) -> tuple[ExplorerConfig, BusConfig]:
    return load_config(ExplorerConfig, "explorer", config_path, **overrides), load_config(BusConfig, "bus", config_path)


@click.group(context_settings=_CONTEXT)
def main() -> None:
    """TaPA explorer: stand at chosen reachable points, look around, list the objects seen."""


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config ([explorer], [bus]).")
@click.option("--id", "instance", help="Id in the liveliness token (default <host>-<pid>).")
@click.option("-v", "--verbose", is_flag=True, help="Debug logging.")
def serve(config_path, instance, verbose) -> None:
    """Serve tapa/explorer/explore until SIGTERM (needs the sim and at least one detector)."""
    setup_logging(verbose)
    config, bus = _configs(config_path, instance=instance)
    from .service import serve as run_service

    try:
        run_service(config, bus)
    except TapaError as exc:
        click.echo(f"tapa-explorer: {exc.message}", err=True)
        sys.exit(1)


@main.command()
@click.argument("scene")
@click.option(
    "--strategy",
    type=click.Choice(["traversal", "random", "centre", "blockwise"]),
    default="blockwise",
    show_default=True,
)
@click.option("--grid", type=float, default=0.75, show_default=True, help="Grid size G in metres.")
@click.option("--rotation", type=int, default=60, show_default=True, help="Unit angle D in degrees (divides 360).")
@click.option("--ratio", type=float, default=1.0, show_default=True, help="Random: N percent of the grid points.")
@click.option("--horizon", type=float, default=30.0, show_default=True, help="Camera pitch, positive looks down.")
@click.option("--max-k", type=int, default=12, show_default=True, help="Block-wise: largest K tried by the elbow.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--width", type=int, default=320, show_default=True)
@click.option("--height", type=int, default=240, show_default=True)
@click.option("--fusion", type=click.Choice(["evidence", "union"]), default="evidence", show_default=True)
@click.option("--min-views", type=int, default=2, show_default=True, help="Evidence fusion: views needed (k).")
@click.option("--json", "as_json", is_flag=True, help="Print the ExploreReply as JSON.")
@click.option("--save-views", type=click.Path(file_okay=False), help="Write every view (PNG) and views.json here.")
@click.option("--contact-sheet", type=click.Path(dir_okay=False), help="Write a PNG of the views plus the map.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config ([explorer], [bus]).")
@click.option("-v", "--verbose", is_flag=True, help="Debug logging.")
def explore(scene, strategy, as_json, save_views, contact_sheet, config_path, verbose, **params) -> None:
    """Explore SCENE now (in this process, over the bus: the sim and detectors must be running)."""
    import msgspec
    from tqdm import tqdm

    from tapa_shared import bus as tbus
    from tapa_shared import codec
    from tapa_shared.schemas import ExploreParams, ExploreRequest

    from . import strategies
    from .engine import Explorer
    from .sheet import Thumbnails, ViewSaver

    setup_logging(verbose)
    config, bus = _configs(config_path)
    try:
        request = msgspec.convert(
            {"scene": scene, "strategy": strategy, "params": msgspec.convert(params, ExploreParams)}, ExploreRequest
        )
        strategies.check_params(request.strategy, request.params)
    except (msgspec.ValidationError, TapaError) as exc:
        raise click.UsageError(str(exc)) from None
    saver = ViewSaver(save_views) if save_views else None
    thumbs = Thumbnails() if contact_sheet else None
    bar = tqdm(total=0, unit="view", file=sys.stderr, disable=None, desc=scene)

    def on_progress(p) -> None:
        if p.stage == "plan":
            bar.reset(total=p.total)
            bar.set_postfix_str(p.message)
        elif p.stage == "view":
            bar.update(1)

    def on_view(view) -> None:
        if saver:
            saver.add(view)
        if thumbs:
            thumbs.add(view)

    try:
        session = tbus.open_session(bus, "tapa-explorer")
    except TapaError as exc:
        click.echo(f"tapa-explorer: {exc.message}", err=True)
        sys.exit(1)
    explorer = Explorer(session, config)
    try:
        reply = explorer.explore(request, on_progress, on_view)
        if contact_sheet:
            _write_sheet(session, config, request, reply, thumbs, contact_sheet)
    except TapaError as exc:
        bar.close()
        click.echo(f"tapa-explorer: [{exc.code}] {exc.message}", err=True)
        sys.exit(1)
    finally:
        explorer.close()
        session.close()
        if saver:
            saver.close()
    bar.close()
    if as_json:
        click.echo(json.dumps(json.loads(codec.encode(reply, "json")), indent=1))
        return
    _print_reply(reply)


def _write_sheet(session, config, request, reply, thumbs, path) -> None:
    from tapa_shared import bus as tbus
    from tapa_shared import keys
    from tapa_shared.schemas import MapReply, MapRequest, ReachableReply, ReachableRequest

    from .sheet import contact_sheet

    grid = request.params.grid
    map_png = None
    try:
        answer = tbus.request(
            session, keys.sim_map(request.scene), MapRequest(grid=grid, poses=reply.poses[:4096]), MapReply, timeout=30
        )
        map_png = answer.image.data
    except TapaError as exc:  # an older sim without the map: draw our own
        click.echo(f"tapa-explorer: sim map unavailable ({exc.message}); drawing the reachable points", err=True)
    reach = tbus.request(session, keys.sim_reachable(request.scene), ReachableRequest(grid=grid), ReachableReply)
    title = f"{request.scene} {request.strategy} G={grid:g} D={request.params.rotation}"
    per_row = 360 // request.params.rotation
    contact_sheet(path, title, thumbs, per_row, reply.n_images, map_png, reach.positions, reply.points, reply.poses)
    click.echo(f"contact sheet written to {path}", err=True)


def _print_reply(reply) -> None:
    click.echo(
        f"{reply.scene} ({reply.room}) {reply.strategy}: {len(reply.points)} points, {reply.n_images} images, "
        f"backend {reply.backend}, {reply.timings.get('total_s', 0):.1f} s"
    )
    if reply.k:
        click.echo(f"block-wise K = {reply.k} (elbow over K = 1..{len(reply.wcss)})")
    click.echo(f"{'object':<22}{'views':>6}{'points':>7}{'best':>7}{'mean':>7}")
    for o in reply.objects:
        click.echo(f"{o.name:<22}{o.views:>6}{o.points:>7}{o.best_score:>7.2f}{o.mean_score:>7.2f}")
    dropped = sorted(set(reply.union) - {o.name for o in reply.objects})
    if dropped:
        click.echo(f"dropped for lack of evidence: {', '.join(dropped)}")


if __name__ == "__main__":
    main()
