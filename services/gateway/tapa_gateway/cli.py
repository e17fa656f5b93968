"""``tapa-gateway``: serve the Zenoh API and the HTTP API in one process."""

from __future__ import annotations

from typing import Any

import click

from tapa_shared.cli import run, service_options

from .config import GatewayConfig
from .service import build


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """TaPA gateway: the client-facing API (Zenoh tapa/plan and HTTP)."""


@main.command()
@service_options
@click.option("--port", "http_port", type=int, help="HTTP port (default from [gateway] http_port, 8080).")
@click.option("--db", "db_path", help="SQLite file (default from [gateway] db_path).")
def serve(**options: Any) -> None:
    """Serve tapa/plan, tapa/explore, tapa/scenes/*/objects over Zenoh and the HTTP API + web page until SIGTERM."""
    run("gateway", GatewayConfig, build, **options)


if __name__ == "__main__":
    main()
