"""`tapa-gateway serve` alone on a real router: its token means HTTP is up, a taken port is an error exit."""

from __future__ import annotations

import signal
import socket
import threading

import httpx
import zenoh

from tapa_shared import keys
from tapatest import VENV_BIN, bus_env, free_port, router_has_caught_up

GATEWAY = str(VENV_BIN / "tapa-gateway")


def _env(router_endpoint: str, tmp_path) -> dict[str, str]:
    return bus_env(router_endpoint, TAPA_GATEWAY_DB_PATH=str(tmp_path / "gateway.sqlite3"))


def test_the_liveliness_token_appears_only_once_http_answers(session, router_endpoint, processes, tmp_path):
    port = free_port()
    health = f"http://127.0.0.1:{port}/healthz"
    answers: list[int | str] = []
    seen = threading.Event()

    def on_token(sample: zenoh.Sample) -> None:
        # Asked from the subscriber's callback itself: the moment the token is seen, not a moment later.
        if sample.kind != zenoh.SampleKind.PUT or seen.is_set():
            return
        try:
            answers.append(httpx.get(health, timeout=5).status_code)
        except httpx.TransportError as exc:
            answers.append(repr(exc))
        seen.set()

    tokens = session.liveliness().declare_subscriber(keys.alive_prefix("gateway"), on_token)
    router_has_caught_up(session)  # the subscriber is in effect before the gateway can declare its token
    try:
        gateway = processes.start("gateway", [GATEWAY, "serve", "--port", str(port)], _env(router_endpoint, tmp_path))
        assert seen.wait(60), processes.log("gateway")
    finally:
        tokens.undeclare()
    assert answers == [200], processes.log("gateway")
    # SIGTERM stops uvicorn with the rest: the process ends and the port is free again.
    assert processes.stop("gateway", signal.SIGTERM, timeout=60) == 0
    assert gateway.returncode == 0
    with socket.socket() as again:
        again.bind(("127.0.0.1", port))


def test_a_port_in_use_is_a_clear_error_exit_and_no_token(session, router_endpoint, processes, tmp_path):
    tokens: list[str] = []
    watch = session.liveliness().declare_subscriber(
        keys.alive("gateway", "second"), lambda sample: tokens.append(str(sample.kind))
    )
    router_has_caught_up(session)  # a token declared by the gateway would reach the subscriber
    try:
        with socket.socket() as taken:
            taken.bind(("127.0.0.1", 0))
            taken.listen()
            port = taken.getsockname()[1]
            args = [GATEWAY, "serve", "--port", str(port), "--id", "second"]
            gateway = processes.start("gateway", args, _env(router_endpoint, tmp_path))
            assert gateway.wait(60) == 1
    finally:
        watch.undeclare()
    log = processes.log("gateway")
    assert f"could not listen on 127.0.0.1:{port}" in log and "--port" in log
    assert "address already in use" in log.lower()
    # Announced only once HTTP is bound, so a gateway that never bound never said it was alive.
    assert tokens == [], log
