"""A Zenoh client of the gateway run as its own process, for a test to kill (importable as ``plancaller``).

``python plancaller.py ENDPOINT REQUEST_ID REQUEST_JSON`` asks ``tapa/plan`` for the
``GatewayPlanRequest`` in REQUEST_JSON through ``Client.call`` made for request REQUEST_ID, so it
holds ``tapa/caller/REQUEST_ID`` while it waits, as every caller in the project does.
"""

from __future__ import annotations

import sys
from pathlib import Path

from tapa_shared import bus, cancel, codec, keys
from tapa_shared.client import Client
from tapa_shared.config import BusConfig
from tapa_shared.schemas import GatewayPlanRequest
from tapatest import bus_env


def start(processes, endpoint: str, request_id: str, request: GatewayPlanRequest) -> str:
    """Run the caller as a child process of ``processes`` (a ``tapatest.Processes``); returns its name there."""
    name = f"caller-{request_id}"
    command = [sys.executable, str(Path(__file__)), endpoint, request_id, codec.encode(request, "json").decode()]
    processes.start(name, command, bus_env(endpoint))
    return name


def main(endpoint: str, request_id: str, request_json: str) -> None:
    session = bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=10), "plan-caller")
    request = codec.decode(request_json.encode(), GatewayPlanRequest, "json")
    with cancel.entered(cancel.Scope(request_id)):
        Client(session, "tapa").call(keys.GATEWAY_PLAN, request)


if __name__ == "__main__":
    main(*sys.argv[1:4])
