"""The planner on the bus: ``tapa/planner/plan``, streaming each step as a Progress partial."""

from __future__ import annotations

import logging

import msgspec

from tapa_shared import keys
from tapa_shared.bus import Emit, Service
from tapa_shared.config import BusConfig
from tapa_shared.schemas import PlanReply, PlanRequest, PlanStep, Progress

from .config import PlannerConfig
from .planner import Planner

log = logging.getLogger("tapa.planner")

SERVICE = "planner"


def step_progress(step: PlanStep, done: int, total: int) -> Progress:
    return Progress(
        stage="step",
        done=done,
        total=total,
        message=f"Step {step.index}. {step.text}",
        data={"step": msgspec.to_builtins(step)},
    )


def handler(planner: Planner):
    def handle(request: PlanRequest, key: str, emit: Emit) -> PlanReply:
        count = 0

        def on_step(step: PlanStep) -> None:
            nonlocal count
            count += 1
            emit(step_progress(step, count, request.options.max_steps))

        return planner.plan(request, on_step)

    return handle


def build_service(
    bus: BusConfig, cfg: PlannerConfig, instance: str | None = None, planner: Planner | None = None
) -> tuple[Service, Planner]:
    """Load the model (TapaError bad_model if it cannot), warm the prompt prefix, declare the queryable."""
    planner = planner or Planner(cfg)
    log.info("planner: prompt prefix of %d tokens evaluated in %.2f s", len(planner.prefix_tokens), planner.warm())
    service = Service(SERVICE, bus, instance)
    # One decoding at a time per model instance; queue_size more may wait, the next gets `busy`.
    service.queryable(
        keys.PLANNER_PLAN, PlanRequest, handler(planner), workers=1, queue_size=cfg.queue_size, streaming=True
    )
    return service, planner
