"""``Client``: one retry and replica policy, against real replica processes on a real router."""

from __future__ import annotations

import signal
import sys
import threading
from collections import Counter

import pytest
from echoreplica import TESTER, WORK

from tapa_shared import keys
from tapa_shared.client import Client
from tapa_shared.endpoint import Component
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import PlanRequest, Progress
from tapatest import ROOT, bus_env, wait_alive, wait_until

SCRIPT = str(ROOT / "tests" / "echoreplica.py")


def _replica(processes, router_endpoint: str, instance: str, *args: str) -> None:
    processes.start(instance, [sys.executable, SCRIPT, router_endpoint, instance, *args], bus_env(router_endpoint))


def _ask(client: Client, text: str = "hi", **kwargs):
    return client.call(WORK, PlanRequest(instruction=text, objects=["Mug"]), **kwargs)


def test_requests_spread_over_replicas_least_loaded(processes, router_endpoint, session) -> None:
    for name in ("r1", "r2"):
        _replica(processes, router_endpoint, name)
    wait_alive(session, "echo", 2, timeout=30)
    client = Client(session, TESTER)
    answered: list[str] = []
    threads = [threading.Thread(target=lambda: answered.append(_ask(client).model)) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    client.close()
    assert Counter(answered) == {"r1": 4, "r2": 4}


def test_a_replica_killed_mid_request_is_answered_by_another_once(processes, router_endpoint, session) -> None:
    # "doomed" sorts first, so the first request goes to it; it hangs on "hang" until killed.
    for name in ("doomed", "r2"):
        _replica(processes, router_endpoint, name)
    wait_alive(session, "echo", 2, timeout=30)
    client = Client(session, TESTER)
    events: list[Progress] = []
    result: list = []
    thread = threading.Thread(target=lambda: result.append(_ask(client, "hang", on_progress=events.append)))
    thread.start()
    assert wait_until(lambda: any(e.message == "doomed" for e in events), 20)
    processes.stop("doomed", signal.SIGKILL)
    thread.join(30)
    client.close()
    assert [r.model for r in result] == ["r2"], "exactly one final answer, from the survivor"
    stages = [e.stage for e in events]
    assert stages == ["step", "retry", "step"], "the reader is told the steps start again"
    assert client.failures["echo", "doomed"] == 1


def test_busy_replicas_are_retried_until_the_deadline(processes, router_endpoint, session) -> None:
    import time

    _replica(processes, router_endpoint, "tiny", "1")  # one running, one queued, the rest are busy
    wait_alive(session, "echo", 1, timeout=30)
    client = Client(session, TESTER)
    answered: list = []
    deadline = time.monotonic() + 25
    threads = [threading.Thread(target=lambda: answered.append(_ask(client, deadline=deadline))) for _ in range(5)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    client.close()
    assert [r.model for r in answered] == ["tiny"] * 5


def test_rogue_and_ghost_tokens_do_not_stop_the_calls(processes, router_endpoint, session) -> None:
    _replica(processes, router_endpoint, "r1")
    wait_alive(session, "echo", 1, timeout=30)
    # A token whose id is no key chunk, and one whose process serves nothing (sorts first).
    rogue = session.liveliness().declare_token("tapa/alive/echo/rogue~1")
    ghost = session.liveliness().declare_token(keys.alive("echo", "aaa-ghost"))
    client = Client(session, TESTER)
    try:
        assert wait_until(lambda: "aaa-ghost" in client.instances("echo"), 10)
        assert "rogue~1" not in client.instances("echo")
        assert [_ask(client).model for _ in range(3)] == ["r1"] * 3
        assert client.failures["echo", "aaa-ghost"] >= 1
    finally:
        client.close()
        rogue.undeclare()
        ghost.undeclare()


def test_no_replica_is_unavailable_after_a_bounded_wait(session) -> None:
    client = Client(session, TESTER, wait_s=0.5)
    with pytest.raises(TapaError) as info:
        _ask(client)
    client.close()
    assert info.value.code == ErrorCode.UNAVAILABLE and "start one" in info.value.message


def test_a_call_the_component_did_not_declare_is_refused(session) -> None:
    with pytest.raises(ValueError, match="does not declare"):
        Client(session, "tapa").call(keys.SIM_SCENES, keys.SIM_SCENES.request())
    with pytest.raises(ValueError, match="unknown component"):
        Client(session, "nobody")
    assert Client(session, Component("x", "a caller with no calls")).component.calls == ()


def test_a_hung_replica_times_out_and_the_request_moves_on(processes, router_endpoint, session) -> None:
    for name in ("doomed", "r2"):  # "doomed" is chosen first and never answers "hang"
        _replica(processes, router_endpoint, name)
    wait_alive(session, "echo", 2, timeout=30)
    client = Client(session, TESTER)
    events: list[Progress] = []
    reply = _ask(client, "hang", timeout=2.0, on_progress=events.append)
    client.close()
    assert reply.model == "r2" and client.failures["echo", "doomed"] == 1
    retry = next(e for e in events if e.stage == "retry")
    assert "Timeout" in retry.message, "Zenoh's own timeout reply must read as a timeout, not as malformed"
