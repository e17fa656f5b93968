"""``tapa-explorer``: serve explorations on the bus, or run one from the command line."""

from __future__ import annotations

import json
import sys

import click

from tapa_shared.cli import explore_options, explore_params, fail, load_config, run, service_options
from tapa_shared.errors import TapaError

from . import strategies
from .config import ExplorerConfig
from .engine import Explorer
from .service import build

_CONTEXT = {"help_option_names": ["-h", "--help"]}


@click.group(context_settings=_CONTEXT)
def main() -> None:
    """TaPA explorer: stand at chosen reachable points, look around, list the objects seen."""


@main.command()
@service_options
def serve(**options) -> None:
    """Serve tapa/explorer/explore until SIGTERM (needs the sim and at least one detector)."""
    run("explorer", ExplorerConfig, build, **options)


@main.command()
@click.argument("scene")
@explore_options
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the strategy and the detectors.")
@click.option("--json", "as_json", is_flag=True, help="Print the ExploreReply as JSON.")
@click.option("--save-views", type=click.Path(file_okay=False), help="Write every view (PNG) and views.json here.")
@click.option("--contact-sheet", type=click.Path(dir_okay=False), help="Write a PNG of the views plus the map.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config ([explorer], [bus]).")
@click.option("-v", "--verbose", is_flag=True, help="Debug logging.")
def explore(scene, seed, as_json, save_views, contact_sheet, config_path, verbose, **options) -> None:
    """Explore SCENE now (in this process, over the bus: the sim and detectors must be running)."""
    import msgspec
    from tqdm import tqdm

    from tapa_shared import codec
    from tapa_shared.bus import open_session, setup_logging
    from tapa_shared.config import BusConfig
    from tapa_shared.schemas import ExploreRequest

    from .sheet import Thumbnails, ViewSaver

    setup_logging(verbose)
    config = load_config(ExplorerConfig, "explorer", config_path)
    bus = load_config(BusConfig, "bus", config_path)
    params = explore_params(options, seed)
    try:
        request = msgspec.convert({"scene": scene, "strategy": options["strategy"], "params": params}, ExploreRequest)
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
        session = open_session(bus, "tapa-explorer")
    except TapaError as exc:
        fail(exc)
    explorer = Explorer(session, config)
    try:
        reply = explorer.explore(request, on_progress, on_view)
        if contact_sheet:
            _write_sheet(explorer, request, reply, thumbs, contact_sheet)
    except TapaError as exc:
        bar.close()
        fail(exc)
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


def _write_sheet(explorer, request, reply, thumbs, path) -> None:
    from tapa_shared import keys
    from tapa_shared.schemas import MapRequest, ReachableRequest

    from .sheet import contact_sheet

    grid = request.params.grid
    map_png = None
    try:
        answer = explorer.sim(keys.SIM_MAP, MapRequest(grid=grid, poses=reply.poses[:4096]), scene=request.scene)
        map_png = answer.image.data
    except TapaError as exc:  # an older sim without the map: draw our own
        click.echo(f"tapa-explorer: sim map unavailable ({exc.message}); drawing the reachable points", err=True)
    reach = explorer.sim(keys.SIM_REACHABLE, ReachableRequest(grid=grid), scene=request.scene)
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
