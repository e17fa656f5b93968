"""Bus helpers against a real Zenoh router on loopback (no mocks)."""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import pytest
import zenoh

from tapa_shared import bus, codec, keys, schemas
from tapa_shared.config import BusConfig, RouterConfig
from tapa_shared.endpoint import Endpoint
from tapa_shared.errors import ErrorCode, TapaError
from tapatest import VENV_BIN, free_port, wait_tokens, wait_until

ECHO = Endpoint("echo.plan", "test/echo", schemas.PlanRequest, schemas.PlanReply, "echo", "echoes", streaming=True)


def _plan_reply(req: schemas.PlanRequest) -> schemas.PlanReply:
    return schemas.PlanReply(
        instruction=req.instruction,
        objects=req.objects,
        steps=[],
        raw="",
        model="echo",
        seed=req.options.seed,
        grammar=req.options.grammar,
    )


@pytest.fixture
def echo_service(bus_config, session):
    """A real Service with a streaming plan queryable that echoes, fails on demand, or blocks.

    Ready only once a query through the router reaches it: a raw ``get`` sent before the router
    has the queryable's declaration gets no reply at all (a flake seen in CI).
    """
    release = threading.Event()
    blocking = threading.Event()

    def handler(req: schemas.PlanRequest, emit):
        if req.instruction == "crash":
            raise RuntimeError("handler bug")
        if req.instruction == "block":
            blocking.set()
            release.wait(30)
        for i in range(3):
            emit(schemas.Progress(stage="step", done=i + 1, total=3))
        return _plan_reply(req)

    service = bus.Service("echo", bus_config, "e1", max_request_bytes=2000)
    service.serve(ECHO, handler, workers=1, queue_size=1)
    service.announce()
    service.release = release
    service.blocking = blocking
    probe = codec.encode(schemas.PlanRequest(instruction="ready?", objects=[]))
    assert wait_until(lambda: any(r.ok for r in session.get("test/echo", payload=probe, timeout=2)), 30)
    yield service
    release.set()
    service.close()


def test_request_streams_progress_then_final(session, echo_service):
    seen = []
    reply = bus.request(
        session,
        "test/echo",
        schemas.PlanRequest(instruction="hi", objects=["A"]),
        schemas.PlanReply,
        on_progress=seen.append,
    )
    assert reply.instruction == "hi" and [p.done for p in seen] == [1, 2, 3]


def _raw_errors(session, payload: bytes, encoding: str | None = None) -> list[TapaError]:
    kwargs = {"encoding": zenoh.Encoding(encoding)} if encoding else {}
    errors = []
    for rep in session.get("test/echo", payload=payload, timeout=5, **kwargs):
        assert rep.err is not None, "bad input must get an error reply"
        errors.append(codec.decode_error(rep.err.payload.to_bytes(), codec.format_of(str(rep.err.encoding))))
    return errors


@pytest.mark.parametrize(
    "payload, code",
    [
        (b"\xc1\xc1", ErrorCode.MALFORMED),
        (codec.encode({"v": 7, "instruction": "x", "objects": []}), ErrorCode.VERSION),
        (codec.encode({"v": 1, "objects": []}), ErrorCode.INVALID),
        (codec.encode({"v": 1, "instruction": "x" * 3000, "objects": []}), ErrorCode.TOO_LARGE),
        (b"", ErrorCode.MALFORMED),
    ],
)
def test_bad_input_gets_an_error_reply_and_service_keeps_serving(session, echo_service, payload, code):
    (err,) = _raw_errors(session, payload)
    assert err.code == code and err.message
    assert bus.request(session, "test/echo", schemas.PlanRequest(instruction="ok", objects=[]), schemas.PlanReply)


def test_json_query_gets_json_reply(session, echo_service):
    body = b'{"v": 1, "instruction": "json please", "objects": ["Mug"]}'
    replies = list(
        session.get(
            "test/echo",
            payload=body,
            encoding=zenoh.Encoding("application/json"),
            timeout=5,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
    )
    final = codec.decode(replies[-1].ok.payload.to_bytes(), schemas.PlanReply, "json")
    assert final.objects == ["Mug"] and str(replies[-1].ok.encoding).startswith("application/json")


def test_unsupported_encoding_is_refused(session, echo_service):
    (err,) = _raw_errors(session, b"xx", "image/png")
    assert err.code == ErrorCode.UNSUPPORTED_ENCODING


def test_handler_bug_is_an_internal_error_not_a_crash(session, echo_service):
    with pytest.raises(TapaError) as info:
        bus.request(session, "test/echo", schemas.PlanRequest(instruction="crash", objects=[]), schemas.PlanReply)
    assert info.value.code == ErrorCode.INTERNAL and "handler bug" in info.value.message
    assert bus.request(session, "test/echo", schemas.PlanRequest(instruction="ok", objects=[]), schemas.PlanReply)


def test_full_queue_answers_busy(session, echo_service):
    results: list = []

    def call(text: str) -> None:
        try:
            results.append(
                bus.request(
                    session,
                    "test/echo",
                    schemas.PlanRequest(instruction=text, objects=[]),
                    schemas.PlanReply,
                    timeout=60,
                )
            )
        except TapaError as exc:
            results.append(exc)

    threads = [threading.Thread(target=call, args=("block",))]
    threads[0].start()
    assert echo_service.blocking.wait(30), "the blocking request never reached the handler"
    # One request running, the queue (size 1) empty: of the next three, one waits and two are refused.
    threads += [threading.Thread(target=call, args=(f"q{i}",)) for i in range(3)]
    for t in threads[1:]:
        t.start()
    assert wait_until(lambda: any(isinstance(r, TapaError) for r in results), 30)
    echo_service.release.set()
    for t in threads:
        t.join(60)
    busy = [r for r in results if isinstance(r, TapaError)]
    assert busy and all(r.code == ErrorCode.BUSY for r in busy)
    assert any(isinstance(r, schemas.PlanReply) and r.instruction == "block" for r in results)


def test_nobody_answering_is_unavailable(session):
    with pytest.raises(TapaError) as info:
        bus.request(session, "test/nobody", schemas.ScenesRequest(), schemas.ScenesReply, timeout=2)
    assert info.value.code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT)


def test_a_service_serves_only_its_own_endpoints(bus_config):
    service = bus.Service("echo", bus_config, "e2")
    try:
        with pytest.raises(ValueError, match="belongs to sim"):
            service.serve(keys.SIM_SCENES, lambda req: req)
    finally:
        service.close()


def test_a_key_expression_query_is_invalid_not_a_crash(bus_config, session):
    scenes = []
    service = bus.Service("sim", bus_config, "s1")
    service.serve(keys.SIM_REACHABLE, lambda req, scene: scenes.append(scene) or req)
    service.announce()
    try:
        wait_tokens(session, {keys.alive("sim", "s1")})
        for key in ("tapa/sim/*/reachable", "tapa/**"):
            replies = list(session.get(key, payload=codec.encode(schemas.ReachableRequest()), timeout=5))
            assert len(replies) == 1 and replies[0].err is not None, key
            assert codec.decode_error(replies[0].err.payload.to_bytes()).code == ErrorCode.INVALID
        assert scenes == [], "the handler must never see a key that is not concrete"
    finally:
        service.close()


def test_liveliness_token_follows_the_service(session, bus_config):
    live = bus.LiveSet(session, "tapa/alive/probe/*")
    service = bus.Service("probe", bus_config, "p1")
    service.announce()
    assert live.wait_for(lambda k: keys.alive("probe", "p1") in k, 30)
    service.close()
    assert live.wait_for(lambda k: not k, 30)
    live.close()


def test_client_started_before_router_waits_for_it():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    opened: list = []
    thread = threading.Thread(
        target=lambda: opened.append(bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=20), "early"))
    )
    thread.start()
    time.sleep(1.5)  # not a wait for a declaration: the client must be trying before the router exists
    router = bus.open_router(RouterConfig(listen=[endpoint]))
    thread.join(25)
    assert opened, "client did not connect once the router came up"
    opened[0].close()
    router.close()


def test_client_without_router_fails_bounded_and_says_why():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(TapaError) as info:  # a wait without bound would hang here until pytest's timeout
        bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=1), "lonely")
    assert info.value.code == ErrorCode.UNAVAILABLE and endpoint in info.value.message


def test_router_process_stops_promptly_on_sigterm():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([str(VENV_BIN / "tapa-router"), "--listen", endpoint], stderr=subprocess.PIPE)
    try:
        session = bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=10), "probe")
        live = bus.LiveSet(session, "tapa/alive/router/*")
        assert live.wait_for(bool, 30)
        live.close()
        session.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0
    finally:
        proc.kill()


def test_two_instances_of_a_service_answer_a_query_once(bus_config, session):
    """Requests that must run once (an exploration, a plan through the gateway) reach one instance."""
    asked: list[str] = []
    services = []
    for name in ("s1", "s2"):
        service = bus.Service("sim", bus_config, name)
        service.serve(keys.SIM_SCENES, lambda req, n=name: asked.append(n) or schemas.ScenesReply(scenes=[]))
        service.announce()
        services.append(service)
    try:
        wait_tokens(session, {keys.alive("sim", "s1"), keys.alive("sim", "s2")})
        for _ in range(5):
            replies = list(bus.request_stream(session, keys.SIM_SCENES.key(), schemas.ScenesRequest(),
                                              schemas.ScenesReply, timeout=30))  # fmt: skip
            assert len(replies) == 1
        assert len(asked) == 5
    finally:
        for service in services:
            service.close()
