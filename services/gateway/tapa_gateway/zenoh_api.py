"""The gateway's Zenoh queryables: ``tapa/plan``, ``tapa/explore``, ``tapa/scenes/<scene>/objects``.

Replies come in the encoding of the query (msgpack or JSON), so a generic Zenoh tool can
send JSON; ``tapa_shared.bus.Service`` does the decoding, validation and error replies.
"""

from __future__ import annotations

from tapa_shared import keys
from tapa_shared.bus import Emit, Service
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ErrorReply,
    ExploreReply,
    ExploreRequest,
    GatewayPlanReply,
    GatewayPlanRequest,
    Progress,
    SceneObjectsReply,
    SceneObjectsRequest,
)

from .jobs import JobManager


def _relay(manager: JobManager, request, emit: Emit):
    job = manager.submit(request)
    for event in job.stream():
        if isinstance(event, Progress):
            emit(event)
        elif isinstance(event, ErrorReply):
            raise TapaError(event.code, event.message, event.details)
        else:
            return event
    raise TapaError(ErrorCode.INTERNAL, f"job {job.id} ended without a result")


def declare(service: Service, manager: JobManager, max_bytes: int, concurrency: int) -> None:
    def plan(request: GatewayPlanRequest, key: str, emit: Emit) -> GatewayPlanReply:
        return _relay(manager, request, emit)

    def explore(request: ExploreRequest, key: str, emit: Emit) -> ExploreReply:
        return _relay(manager, request, emit)

    def scene_objects(request: SceneObjectsRequest, key: str) -> SceneObjectsReply:
        scene = keys.chunk(key, 2)
        stored = manager.store.latest_scene_objects(scene)
        if stored is None:
            raise TapaError(ErrorCode.NOT_FOUND, f"no object list stored for {scene} yet: explore it first")
        return SceneObjectsReply(
            scene=scene, strategy=stored.strategy, objects=stored.objects, created_at=stored.created_at
        )

    # Each waiting client holds a thread while its job runs; the job queue bounds the work.
    service.queryable(
        keys.GATEWAY_PLAN,
        GatewayPlanRequest,
        plan,
        streaming=True,
        workers=concurrency,
        queue_size=concurrency,
        max_bytes=max_bytes,
    )
    service.queryable(
        keys.GATEWAY_EXPLORE,
        ExploreRequest,
        explore,
        streaming=True,
        workers=4,
        queue_size=concurrency,
        max_bytes=max_bytes,
    )
    service.queryable(keys.SCENE_OBJECTS_ANY, SceneObjectsRequest, scene_objects, workers=2, max_bytes=max_bytes)
