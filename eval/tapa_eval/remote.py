"""The services TaPA-Bench talks to, over the bus: ground truth (sim), object lists (explorer), plans (planner).

One Zenoh session per run; every reply is cached per run where the same question comes back
(truth per scene, an exploration per scene/strategy/params), so a task file with three tasks
per scene explores each scene once.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TypeVar

import msgspec

from tapa_shared import bus, keys
from tapa_shared.config import BusConfig
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ExploreParams,
    ExploreReply,
    ExploreRequest,
    Message,
    PlanOptions,
    PlanReply,
    PlanRequest,
    Progress,
    ScenesReply,
    ScenesRequest,
    TruthReply,
    TruthRequest,
)

log = logging.getLogger("tapa.eval")
T = TypeVar("T")


def first_reply(
    session,
    key: str,
    message: Message,
    reply_type: type[T],
    timeout: float,
    on_progress: Callable[[Progress], None] | None = None,
    max_bytes: int = 1 << 26,
) -> T:
    """Request/reply that returns on the first final reply.

    ``bus.request`` waits for the reply stream to end, i.e. for every queryable that matched; a
    replica that went away mid-query then costs the whole timeout, on every later query of the
    same session too (seen with a planner stopped while a query was in flight). The benchmark
    asks one question and needs one answer.
    """
    for item in bus.request_stream(session, key, message, Progress | reply_type, timeout, max_bytes):
        if isinstance(item, reply_type):
            return item
        if on_progress is not None:
            on_progress(item)
    raise TapaError(ErrorCode.INTERNAL, f"{key} sent progress but no final reply")


class Remote:
    """A lazily opened bus session with the calls the benchmark makes."""

    def __init__(self, config: BusConfig, explore_timeout_s: float = 600.0, plan_timeout_s: float = 300.0):
        self.config = config
        self.explore_timeout_s = explore_timeout_s
        self.plan_timeout_s = plan_timeout_s
        self._session = None
        self._truth: dict[str, TruthReply] = {}
        self._explored: dict[bytes, ExploreReply] = {}

    @property
    def session(self):
        if self._session is None:
            self._session = bus.open_session(self.config, "tapa-eval")
        return self._session

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> Remote:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def scenes(self) -> dict[str, str]:
        """Scene id -> room type, as the simulator serves them."""
        reply = first_reply(self.session, keys.SIM_SCENES, ScenesRequest(), ScenesReply, self.config.request_timeout_s)
        return {s.scene: s.room for s in reply.scenes}

    def truth(self, scene: str) -> TruthReply:
        if scene not in self._truth:
            self._truth[scene] = first_reply(
                self.session, keys.sim_truth(scene), TruthRequest(), TruthReply, self.config.request_timeout_s
            )
        return self._truth[scene]

    def explore(
        self, scene: str, strategy: str, params: ExploreParams, on_progress: Callable[[Progress], None] | None = None
    ) -> ExploreReply:
        request = ExploreRequest(scene=scene, strategy=strategy, params=params)  # type: ignore[arg-type]
        cache_key = msgspec.msgpack.encode(request)
        if cache_key not in self._explored:
            self._explored[cache_key] = first_reply(
                self.session, keys.EXPLORER_EXPLORE, request, ExploreReply, self.explore_timeout_s, on_progress
            )
        return self._explored[cache_key]

    def plan(self, instruction: str, objects: list[str], options: PlanOptions) -> PlanReply:
        request = PlanRequest(instruction=instruction, objects=objects, options=options)
        return first_reply(self.session, keys.PLANNER_PLAN, request, PlanReply, self.plan_timeout_s)
