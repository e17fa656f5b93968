"""The services TaPA-Bench talks to, over the bus: ground truth (sim), object lists (explorer), plans (planner).

One Zenoh session per run; every reply is cached per run where the same question comes back
(truth per scene, an exploration per scene/strategy/params), so a task file with three tasks
per scene explores each scene once.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import msgspec

from tapa_shared import bus, keys
from tapa_shared.config import BusConfig
from tapa_shared.schemas import (
    ExploreParams,
    ExploreReply,
    ExploreRequest,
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
        reply = bus.request(
            self.session, keys.SIM_SCENES, ScenesRequest(), ScenesReply, timeout=self.config.request_timeout_s
        )
        return {s.scene: s.room for s in reply.scenes}

    def truth(self, scene: str) -> TruthReply:
        if scene not in self._truth:
            self._truth[scene] = bus.request(
                self.session,
                keys.sim_truth(scene),
                TruthRequest(),
                TruthReply,
                timeout=self.config.request_timeout_s,
                max_bytes=1 << 26,
            )
        return self._truth[scene]

    def explore(
        self, scene: str, strategy: str, params: ExploreParams, on_progress: Callable[[Progress], None] | None = None
    ) -> ExploreReply:
        request = ExploreRequest(scene=scene, strategy=strategy, params=params)  # type: ignore[arg-type]
        cache_key = msgspec.msgpack.encode(request)
        if cache_key not in self._explored:
            self._explored[cache_key] = bus.request(
                self.session,
                keys.EXPLORER_EXPLORE,
                request,
                ExploreReply,
                timeout=self.explore_timeout_s,
                on_progress=on_progress,
                max_bytes=1 << 26,
            )
        return self._explored[cache_key]

    def plan(self, instruction: str, objects: list[str], options: PlanOptions) -> PlanReply:
        return bus.request(
            self.session,
            keys.PLANNER_PLAN,
            PlanRequest(instruction=instruction, objects=objects, options=options),
            PlanReply,
            timeout=self.plan_timeout_s,
            max_bytes=1 << 24,
        )
