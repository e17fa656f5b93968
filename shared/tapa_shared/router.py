"""``tapa-router``: a Zenoh router in Python (there is no zenohd package to install here)."""

from __future__ import annotations

import logging
import signal
import threading

import click
import zenoh

from .bus import default_instance_id, open_router, setup_logging
from .cli import load_config
from .config import RouterConfig
from .keys import alive

log = logging.getLogger("tapa.router")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config file ([router] table).")
@click.option("--listen", multiple=True, help="Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.")
@click.option(
    "--connect", multiple=True, help="Another router to peer with (repeatable), e.g. tcp/10.0.0.5:7447 on another host."
)
@click.option("--zid", help="Zenoh id of this router (hex, no leading zero); random by default.")
@click.option("--id", "instance", help="Instance id in its liveliness token (default <host>-<pid>).")
@click.option("--acl", "acl_file", type=click.Path(exists=True, dir_okay=False), help="Zenoh access-control JSON5.")
@click.option(
    "--credentials",
    "credentials_file",
    type=click.Path(exists=True, dir_okay=False),
    help="user:password lines; clients must then authenticate.",
)
@click.option("-v", "--verbose", is_flag=True, help="Debug logging.")
def main(
    config_path: str | None,
    listen: tuple[str, ...],
    connect: tuple[str, ...],
    zid: str | None,
    instance: str | None,
    acl_file: str | None,
    credentials_file: str | None,
    verbose: bool,
) -> None:
    """Run the Zenoh router every TaPA service connects to (loopback by default).

    With --connect it also peers with other routers (TAPA_ROUTER_USER and TAPA_ROUTER_PASSWORD
    are the login it presents to them), so local processes reach the services behind them.
    """
    setup_logging(verbose)
    cfg = load_config(
        RouterConfig,
        "router",
        config_path,
        listen=list(listen) or None,
        connect=list(connect) or None,
        zid=zid,
        acl_file=acl_file,
        credentials_file=credentials_file,
    )
    try:
        token_key = alive("router", instance or default_instance_id())
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--id") from None
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = open_router(cfg)
    except (OSError, zenoh.ZError) as exc:
        raise click.ClickException(f"cannot start the router on {', '.join(cfg.listen)}: {exc}") from None
    try:
        token = session.liveliness().declare_token(token_key)
        log.info("router %s listening on %s", session.info.zid(), ", ".join(cfg.listen))
        if cfg.connect:
            log.info("router peering with %s", ", ".join(cfg.connect))
        stop.wait()
        token.undeclare()
    finally:
        session.close()
    log.info("router stopped")


if __name__ == "__main__":
    main()
