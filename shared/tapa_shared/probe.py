"""``python -m tapa_shared.probe SERVICE INSTANCE``: exit 0 while that instance's liveliness token is up.

A container probe for services that listen on no port of their own (Kubernetes ``exec`` probes):
the token ``tapa/alive/<service>/<instance>`` means the process reached the router and serves
its endpoints. The bus comes from ``[bus]`` and ``TAPA_BUS_*`` as for the service itself, so the
probe logs in with the container's own credentials. Exit 1 (one line on stderr) otherwise.
"""

from __future__ import annotations

import dataclasses

import click

from . import keys
from .bus import LiveSet, open_session
from .cli import fail, load_config
from .config import BusConfig
from .errors import ErrorCode, TapaError


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("service")
@click.argument("instance")
@click.option("--timeout", default=5.0, show_default=True, help="Seconds to wait for the router and the token.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="TOML config file ([bus] table).")
def main(service: str, instance: str, timeout: float, config_path: str | None) -> None:
    try:
        key = keys.alive(service, instance)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    bus = load_config(BusConfig, "bus", config_path)
    try:
        session = open_session(dataclasses.replace(bus, connect_timeout_s=min(bus.connect_timeout_s, timeout)), "probe")
    except TapaError as exc:
        fail(exc)
    try:
        live = LiveSet(session, key)
        if not live.wait_for(bool, timeout):
            fail(TapaError(ErrorCode.UNAVAILABLE, f"no liveliness token {key} within {timeout:g} s"))
        live.close()
    finally:
        session.close()


if __name__ == "__main__":
    main()
