"""``tapa-router``: a Zenoh router in Python (there is no zenohd package to install here)."""

from __future__ import annotations

import logging
import signal
import threading

import click
import zenoh

from .bus import open_router, setup_logging
from .cli import load_config
from .config import RouterConfig

log = logging.getLogger("tapa.router")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config file ([router] table).")
@click.option("--listen", multiple=True, help="Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.")
@click.option("--acl", "acl_file", type=click.Path(exists=True, dir_okay=False), help="Zenoh access-control JSON5.")
@click.option(
    "--credentials",
    "credentials_file",
    type=click.Path(exists=True, dir_okay=False),
    help="user:password lines; clients must then authenticate.",
)
@click.option("-v", "--verbose", is_flag=True, help="Debug logging.")
def main(
    config_path: str | None, listen: tuple[str, ...], acl_file: str | None, credentials_file: str | None, verbose: bool
) -> None:
    """Run the Zenoh router every TaPA service connects to (loopback by default)."""
    setup_logging(verbose)
    cfg = load_config(
        RouterConfig,
        "router",
        config_path,
        listen=list(listen) or None,
        acl_file=acl_file,
        credentials_file=credentials_file,
    )
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = open_router(cfg)
    except (OSError, zenoh.ZError) as exc:
        raise click.ClickException(f"cannot start the router on {', '.join(cfg.listen)}: {exc}") from None
    try:
        token = session.liveliness().declare_token(f"tapa/alive/router/{session.info.zid()}")
        log.info("router listening on %s", ", ".join(cfg.listen))
        stop.wait()
        token.undeclare()
    finally:
        session.close()
    log.info("router stopped")


if __name__ == "__main__":
    main()
