"""``tapa-gateway serve``: the Zenoh API and the HTTP API in one process."""

from __future__ import annotations

import logging
import sys

import click
import uvicorn

from tapa_shared import bus
from tapa_shared.cli import load_config
from tapa_shared.config import BusConfig
from tapa_shared.errors import TapaError

from . import zenoh_api
from .config import GatewayConfig
from .http_api import create_app
from .jobs import JobManager
from .store import Store

log = logging.getLogger("tapa.gateway")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """TaPA gateway: the client-facing API (Zenoh tapa/plan and HTTP)."""


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config file.")
@click.option("--id", "instance", help="Instance id for the liveliness token (default host-pid).")
@click.option("--port", type=int, help="HTTP port (default from [gateway] http_port, 8080).")
@click.option("--db", "db_path", help="SQLite file (default from [gateway] db_path).")
@click.option("-v", "--verbose", is_flag=True)
def serve(config_path: str | None, instance: str | None, port: int | None, db_path: str | None, verbose: bool) -> None:
    """Serve tapa/plan, tapa/explore, tapa/scenes/*/objects over Zenoh and the HTTP API + web page."""
    bus.setup_logging(verbose)
    bus_cfg = load_config(BusConfig, "bus", config_path)
    cfg = load_config(GatewayConfig, "gateway", config_path, http_port=port, db_path=db_path)
    store = Store(cfg.db_path)
    if (n := store.mark_interrupted()) > 0:
        log.warning("%d request(s) left unfinished by a previous gateway are now marked interrupted", n)
    try:
        service = bus.Service("gateway", bus_cfg, instance)
    except TapaError as exc:
        click.echo(f"tapa-gateway: {exc.message}", err=True)
        sys.exit(1)
    manager = JobManager(service.session, store, cfg)
    zenoh_api.declare(service, manager, cfg.max_request_bytes, concurrency=32)
    app = create_app(manager, cfg)
    service.announce()
    try:
        # uvicorn owns SIGTERM/SIGINT here and returns when asked to stop.
        uvicorn.run(app, host=cfg.http_host, port=cfg.http_port, log_level="warning", timeout_graceful_shutdown=3)
    finally:
        manager.close()
        service.close()
        store.close()


if __name__ == "__main__":
    main()
