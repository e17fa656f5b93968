"""The gateway process: the store, the jobs, the Zenoh endpoints and the HTTP server.

``build`` returns only once the HTTP port is bound, so the liveliness token that ``run``
announces afterwards means both APIs answer.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import uvicorn
from fastapi import FastAPI

from tapa_shared.bus import Service
from tapa_shared.client import Client
from tapa_shared.errors import ErrorCode, TapaError

from . import zenoh_api
from .config import GatewayConfig
from .http_api import create_app
from .jobs import JobManager
from .store import Store

log = logging.getLogger("tapa.gateway")

# Binding takes milliseconds; this bounds a start-up that hangs instead of failing.
HTTP_START_S = 30.0


def build(service: Service, config: GatewayConfig) -> Callable[[], None]:
    """Open the store, start the jobs, serve the Zenoh endpoints and the HTTP API; return the cleanup."""
    store = Store(config.db_path)
    if (n := store.mark_interrupted()) > 0:
        log.warning("%d request(s) left unfinished by a previous gateway are now marked interrupted", n)
    client = Client(service.session, "gateway")
    manager = JobManager(client, store, config)

    def close_jobs() -> None:
        manager.close()
        client.close()
        store.close()

    try:
        zenoh_api.serve(service, manager, config)
        stop_http = _start_http(create_app(manager, config), config)
    except BaseException:
        close_jobs()
        raise

    def cleanup() -> None:
        stop_http()
        close_jobs()

    return cleanup


def _start_http(app: FastAPI, config: GatewayConfig) -> Callable[[], None]:
    """Run uvicorn on a thread (it leaves the signals to ``Service.run``) until the port is bound."""
    server = uvicorn.Server(
        uvicorn.Config(
            app, host=config.http_host, port=config.http_port, log_level="warning", timeout_graceful_shutdown=3
        )
    )
    thread = threading.Thread(target=server.run, name="gateway-http", daemon=True)
    thread.start()
    deadline = time.monotonic() + HTTP_START_S
    while not server.started:
        # uvicorn logs why it could not bind (the port is in use, the address is not ours) and ends its thread.
        if not thread.is_alive() or time.monotonic() > deadline:
            server.should_exit = True
            raise TapaError(
                ErrorCode.UNAVAILABLE,
                f"the HTTP API could not listen on {config.http_host}:{config.http_port} (is the port in use? "
                "uvicorn says why above): choose another with --port or [gateway] http_port",
                {"host": config.http_host, "port": config.http_port},
            )
        time.sleep(0.01)
    log.info("gateway: HTTP API on http://%s:%d", config.http_host, config.http_port)

    def stop() -> None:
        server.should_exit = True
        # uvicorn waits timeout_graceful_shutdown for open streams, then cancels them.
        thread.join(timeout=5.0)

    return stop
