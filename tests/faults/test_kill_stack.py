"""Services of a whole stack killed mid-request: every request is answered once, by a retry or with a
clear ``unavailable``, never twice and never with ``internal``; then the stack serves again.

One stack for the module; each test puts back what it killed (the router test comes last).
"""

from __future__ import annotations

import os
import signal
import threading
import time

import httpx
import pytest

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ExploreParams, GatewayPlanReply, GatewayPlanRequest, PlanOptions, Progress
from tapatest import Stack, wait_alive, wait_until

PLAN_KEY = keys.GATEWAY_PLAN.key()
FAST = PlanOptions(max_tokens=48)


@pytest.fixture
def http(stack: Stack):
    with httpx.Client(base_url=stack.url, timeout=300) as c:
        yield c


class Asked:
    """One ``tapa/plan`` request on a thread: its progress events, then its one answer or error."""

    def __init__(self, session, request: GatewayPlanRequest, timeout: float = 300):
        self.events: list[Progress] = []
        self.answers: list[GatewayPlanReply] = []
        self.errors: list[TapaError] = []
        self._thread = threading.Thread(target=self._ask, args=(session, request, timeout))
        self._thread.start()

    def _ask(self, session, request: GatewayPlanRequest, timeout: float) -> None:
        try:
            reply = bus.request(session, PLAN_KEY, request, GatewayPlanReply, timeout, self.events.append)
            self.answers.append(reply)
        except TapaError as exc:
            self.errors.append(exc)

    def saw(self, stage: str) -> bool:
        return any(e.stage == stage for e in self.events)

    def join(self, timeout: float = 300) -> None:
        self._thread.join(timeout)
        assert len(self.answers) + len(self.errors) == 1, (self.answers, self.errors)

    @property
    def stages(self) -> list[str]:
        return [e.stage for e in self.events]


def _explore_then_plan(strategy: str, **params) -> GatewayPlanRequest:
    return GatewayPlanRequest(
        instruction="Turn on the TV",
        scene="FloorPlan201",
        refresh=True,
        options=FAST,
        strategy=strategy,
        params=ExploreParams(**params),
    )


def _history_rows(http: httpx.Client, request_id: str) -> list[dict]:
    return [row for row in http.get("/v1/history", params={"limit": 1000}).json() if row["id"] == request_id]


def test_an_explorer_stopped_mid_exploration_answers_unavailable_not_internal(stack, client):
    """SIGTERM: the explorer closes its Client while an exploration still runs; the caller must read that
    as the service going away (and retry), not as a bug (before the fix: ``internal``, an HTTP 500)."""
    asked = Asked(client, _explore_then_plan("traversal", grid=0.5, rotation=30))  # many views: seconds of work
    try:
        assert wait_until(lambda: sum(s == "view" for s in asked.stages) >= 3, 120), asked.stages
        stack.procs.stop("explorer", signal.SIGTERM)
        asked.join()
    finally:
        stack.start("explorer")
        wait_alive(client, "explorer", 1, timeout=60)
    (error,) = asked.errors  # hundreds of views: the exploration cannot have ended
    assert error.code == ErrorCode.UNAVAILABLE, error
    assert "retry" in asked.stages, "unavailable is retried (once, for an exploration)"


def test_an_explorer_killed_mid_exploration_is_retried_on_another_and_answered_once(stack, client, http):
    """SIGKILL: the exploration starts again on the other explorer; one plan, one stored request."""
    detector = stack.procs.procs["detector.1"].pid
    os.killpg(detector, signal.SIGSTOP)  # the first explorer waits on its first frame until it is killed
    try:
        asked = Asked(client, _explore_then_plan("centre", rotation=120))
        assert wait_until(lambda: asked.saw("plan"), 60), asked.stages
        stack.start("explorer.2", "xb")  # started only now, so the first one surely holds the request
        wait_alive(client, "explorer", 2, timeout=60)
        stack.procs.stop("explorer", signal.SIGKILL)
        os.killpg(detector, signal.SIGCONT)
        asked.join()
    finally:
        os.killpg(detector, signal.SIGCONT)
        stack.procs.stop("explorer.2")
        stack.start("explorer")
    (reply,) = asked.answers
    assert reply.plan.steps and reply.explore is not None and reply.explore.n_images == 3
    stages = asked.stages
    assert "retry" in stages and stages.index("retry") > stages.index("plan"), stages
    assert stages[stages.index("retry") :].count("plan") == 1, "the survivor explored it once more"
    assert [row["status"] for row in _history_rows(http, reply.request_id)] == ["done"]
    wait_alive(client, "explorer", 1, timeout=60)


def test_gateway_killed_mid_request_shows_it_interrupted(stack, http, client):
    r = http.post(
        "/v1/plans?wait=false",
        json={
            "instruction": "Make coffee",
            "scene": "FloorPlan2",
            "strategy": "traversal",
            "params": {"grid": 0.25, "rotation": 30},
        },
    )
    assert r.status_code == 202
    request_id = r.json()["id"]
    time.sleep(1.0)
    assert http.get(f"/v1/plans/{request_id}").json()["status"] in ("accepted", "running")
    stack.procs.stop("gateway", signal.SIGKILL)
    stack.start("gateway")
    wait_alive(client, "gateway", 1, timeout=60)
    for _ in range(100):
        try:
            row = http.get(f"/v1/plans/{request_id}").json()
            break
        except httpx.TransportError:
            time.sleep(0.2)
    assert row["status"] == "interrupted" and row["error_code"] == "interrupted"


def test_the_stack_survives_a_router_restart(stack, client, http):
    """SIGKILL the router with a plan in flight on each API, start it again on the same port: the Zenoh
    client's request fails clearly, the HTTP one is retried by the gateway and answered once; no service
    restarts; new requests succeed."""
    others = {name: proc.pid for name, proc in stack.procs.procs.items() if name != "router" and proc.poll() is None}
    request = GatewayPlanRequest(instruction="Turn on the TV", objects=["Television", "Sofa"], options=FAST)
    assert bus.request(client, PLAN_KEY, request, GatewayPlanReply, timeout=120).plan.steps
    planner = stack.procs.procs["planner"].pid
    os.killpg(planner, signal.SIGSTOP)  # both requests surely in flight when the router dies
    over_http: list[httpx.Response] = []
    body = {"instruction": "Turn on the lamp", "objects": ["FloorLamp", "Sofa"], "options": {"max_tokens": 48}}
    waiting = threading.Thread(target=lambda: over_http.append(http.post("/v1/plans", json=body)))
    try:
        asked = Asked(client, request, timeout=20)
        waiting.start()
        assert wait_until(lambda: asked.saw("planning") and len(http.get("/v1/history").json()) > 1, 30)
        stack.procs.stop("router", signal.SIGKILL)
        stack.start("router")
        restarted = time.monotonic()
    finally:
        os.killpg(planner, signal.SIGCONT)
    asked.join(60)
    assert not asked.answers and asked.errors[0].code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT), asked.errors

    answers: list[GatewayPlanReply] = []

    def plan_again() -> bool:
        try:
            answers.append(bus.request(client, PLAN_KEY, request, GatewayPlanReply, timeout=30))
            return True
        except TapaError as exc:  # not every service has rejoined yet
            assert exc.code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT), exc
            return False

    assert wait_until(plan_again, timeout=90, step=0.2), "no plan after the router came back"
    print(f"router restart: a plan succeeded again {time.monotonic() - restarted:.1f} s after the restart")
    assert answers[-1].plan.steps
    waiting.join(300)
    (answered,) = over_http
    assert answered.status_code == 200 and answered.json()["plan"]["steps"], answered.text
    assert [row["status"] for row in _history_rows(http, answered.json()["request_id"])] == ["done"]
    assert {name: stack.procs.procs[name].pid for name in others} == others, "no service had to restart"
    assert all(stack.procs.procs[name].poll() is None for name in others)
