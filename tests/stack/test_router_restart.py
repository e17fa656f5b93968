"""The stack after its router restarts: every session reconnects on its own, plans work again."""

from __future__ import annotations

import signal

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import GatewayPlanReply, GatewayPlanRequest, PlanOptions
from tapatest import wait_until


def test_the_stack_survives_a_router_restart(stack, client):
    """SIGKILL the router, start it again on the same port: no service restarts, a plan comes through."""
    others = {name: proc.pid for name, proc in stack.procs.procs.items() if name != "router"}
    request = GatewayPlanRequest(
        instruction="Turn on the TV", objects=["Television", "Sofa"], options=PlanOptions(max_tokens=64)
    )
    assert bus.request(client, keys.GATEWAY_PLAN.key(), request, GatewayPlanReply, timeout=120).plan.steps
    stack.procs.stop("router", signal.SIGKILL)
    stack.start("router")
    answers: list[GatewayPlanReply] = []

    def plan_again() -> bool:
        try:
            answers.append(bus.request(client, keys.GATEWAY_PLAN.key(), request, GatewayPlanReply, timeout=30))
            return True
        except TapaError as exc:  # not every service has rejoined yet
            assert exc.code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT), exc
            return False

    assert wait_until(plan_again, timeout=90, step=0.5), "no plan after the router came back"
    assert answers[-1].plan.steps
    assert {name: stack.procs.procs[name].pid for name in others} == others, "no service had to restart"
    assert all(stack.procs.procs[name].poll() is None for name in others)
