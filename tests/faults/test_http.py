"""The HTTP API under hostile clients: tokens on every route, bodies that lie or never end, 50 waiting clients.

The routes come from the app itself (``create_app``), so a route added later is checked too.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
from collections.abc import Iterator

import httpx
import pytest

from tapa_gateway.config import GatewayConfig
from tapa_gateway.http_api import create_app
from tapa_gateway.jobs import JobManager
from tapa_gateway.store import Store
from tapa_shared.client import Client
from tapatest import VENV_BIN, Stack, free_port, http_healthy, wait_until

TOKEN = "s3cret-token"
LIVING = ["Television", "RemoteControl", "Sofa", "FloorLamp", "CoffeeTable"]
JSON = {"content-type": "application/json"}
# Routes anyone may read without the token: the page, its files, health and the API's own description.
PUBLIC = {"/", "/healthz", "/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc", "/static"}
PATH_VALUES = {"plan_id": "0123456789abcdef", "scene": "FloorPlan201"}


def _routes(session, tmp_path) -> list[tuple[str, str]]:
    """(method, path with its parameters filled in) of every operation of the gateway's app, from the
    document the app itself generates from its routes (the web page and its files are not in it)."""
    store = Store(tmp_path / "routes.sqlite3")
    client = Client(session, "gateway")
    manager = JobManager(client, store, GatewayConfig(workers=1))
    try:
        paths = create_app(manager, GatewayConfig()).openapi()["paths"]
    finally:
        manager.close()
        client.close()
        store.close()
    return [(method.upper(), path.format(**PATH_VALUES)) for path, ops in paths.items() for method in ops]


@pytest.fixture(scope="module")
def guarded(fault_stack: Stack, tmp_path_factory) -> Iterator[str]:
    """A second gateway on the fault stack that requires the API token."""
    port = free_port()
    env = {
        **fault_stack.env,
        "TAPA_GATEWAY_API_TOKEN": TOKEN,
        "TAPA_GATEWAY_HTTP_PORT": str(port),
        "TAPA_GATEWAY_DB_PATH": str(tmp_path_factory.mktemp("guarded") / "guarded.sqlite3"),
    }
    fault_stack.procs.start("guarded", [str(VENV_BIN / "tapa-gateway"), "serve", "--id", "guarded"], env)
    url = f"http://127.0.0.1:{port}"
    try:
        assert wait_until(lambda: http_healthy(url), 60), fault_stack.procs.log("guarded")[-2000:]
        yield url
    finally:
        fault_stack.procs.stop("guarded")


WRONG = {
    "missing": {},
    "wrong": {"Authorization": f"Bearer {TOKEN}x"},
    "prefix": {"Authorization": f"Bearer {TOKEN[:-1]}"},
    "empty": {"Authorization": "Bearer"},
    "other scheme": {"Authorization": f"Basic {TOKEN}"},
    "no scheme": {"Authorization": TOKEN},
}


def test_every_route_refuses_a_missing_or_wrong_token(guarded, fault_client, tmp_path):
    routes = _routes(fault_client, tmp_path)
    api = [(m, p) for m, p in routes if p.startswith("/v1/")]
    assert len(api) >= 8, routes
    assert {p.split("/{")[0] for _, p in routes if not p.startswith("/v1/")} <= PUBLIC, "a new route outside /v1"
    with httpx.Client(base_url=guarded, timeout=30) as http:
        for method, path in api:
            for why, headers in WRONG.items():
                r = http.request(method, path, headers={**JSON, **headers}, content=b"{}")
                assert r.status_code == 401 and r.json()["code"] == "unauthorized", (method, path, why, r.text)
            # The right token (any case of the scheme) gets past the guard: whatever the route says, not 401.
            for scheme in ("Bearer", "bearer"):
                r = http.request(method, path, headers={**JSON, "Authorization": f"{scheme} {TOKEN}"}, content=b"{")
                assert r.status_code != 401, (method, path, r.text)
        for path in ("/", "/healthz", "/openapi.json", "/static/app.js"):
            assert http.get(path).status_code == 200, path


def _body_routes(session, tmp_path) -> list[str]:
    return [p for m, p in _routes(session, tmp_path) if m in ("POST", "PUT", "PATCH")]


# body (bytes, or a generator for a chunked body without Content-Length), headers, expected status
BODIES = {
    "too large": (b'{"instruction": "' + b"x" * 300_000 + b'"}', JSON, 413),
    "too large, chunked": (lambda: iter([b'{"instruction": "', b"x" * 200_000, b"x" * 200_000, b'"}']), JSON, 413),
    "deep": (b'{"objects": ' + b"[" * 50_000 + b"]" * 50_000 + b"}", JSON, 400),
    "deep, chunked": (lambda: iter([b'{"objects": ', b"[" * 50_000, b"]" * 50_000, b"}"]), JSON, 400),
    "bad UTF-8": (b'{"type": "\xff\xfe"}', JSON, 400),  # the type tag: a field of every body
    "not JSON": (b"{not json", JSON, 400),
    "empty": (b"", JSON, 400),
    # What a page on another site can make a browser send without asking (CSRF): refused.
    "form": (b"x=1", {"content-type": "application/x-www-form-urlencoded"}, 415),
    "text": (b'{"instruction": "x", "objects": ["Mug"]}', {"content-type": "text/plain"}, 415),
    "no content type": (b'{"instruction": "x", "objects": ["Mug"]}', {}, 415),
}


@pytest.mark.parametrize("case", BODIES)
def test_hostile_bodies_on_every_route_that_takes_one(fault_http, fault_client, tmp_path, case):
    body, headers, status = BODIES[case]
    for path in _body_routes(fault_client, tmp_path):
        r = fault_http.post(path, headers=headers, content=body() if callable(body) else body)
        assert r.status_code == status, (path, r.text)
        assert r.json()["code"] and r.json()["message"]


def _raw(port: int, head: bytes, body: bytes = b"") -> bytes:
    """What the server answers to bytes no HTTP client library would send."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(head + body)
        s.shutdown(socket.SHUT_WR)
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    return answer


def test_a_body_that_claims_gigabytes_is_refused_before_it_is_read(fault_stack):
    head = (
        b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 10000000000\r\n\r\n"
    )
    assert _raw(fault_stack.http_port, head, b'{"instruction": "x"').startswith(b"HTTP/1.1 413")


def test_a_body_shorter_than_its_length_is_an_error_not_a_hang(fault_stack):
    head = b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 500\r\n\r\n"
    answer = _raw(fault_stack.http_port, head, b'{"instruction": "x", "objects": ["Mug"]}')
    assert not answer.startswith(b"HTTP/1.1 2") and b" 500 " not in answer[:20]


def test_fifty_clients_waiting_on_plans_do_not_stall_the_other_routes(fault_stack, fault_http):
    """Waiting clients (?wait=true and SSE) hold no worker thread: with the planner frozen, every
    other route still answers at once, and once it thaws every client gets its own plan."""
    planner = fault_stack.procs.procs["planner"].pid
    os.killpg(planner, signal.SIGSTOP)
    results: dict[int, int] = {}
    before = len(fault_http.get("/v1/history", params={"limit": 1000}).json())

    def wait_for_plan(n: int) -> None:
        body = {"instruction": f"client {n}: turn on the lamp", "objects": LIVING, "options": {"max_tokens": 24}}
        params = {"stream": "true"} if n % 5 == 0 else {}
        with httpx.Client(base_url=fault_stack.url, timeout=600) as c:
            results[n] = c.post("/v1/plans", json=body, params=params).status_code

    threads = [threading.Thread(target=wait_for_plan, args=(n,)) for n in range(50)]
    try:
        for t in threads:
            t.start()
        history = lambda: len(fault_http.get("/v1/history", params={"limit": 1000}).json())  # noqa: E731
        assert wait_until(lambda: history() >= before + 50, 60)
        # Routes that run on worker threads themselves: they must find one free.
        assert fault_http.get("/v1/scenes", timeout=10).status_code == 200
        assert fault_http.get("/healthz", timeout=10).status_code == 200
    finally:
        os.killpg(planner, signal.SIGCONT)
    for t in threads:
        t.join(600)
    assert sorted(results) == list(range(50)) and set(results.values()) == {200}
