"""The gateway's Zenoh endpoints: ``tapa/plan``, ``tapa/explore``, ``tapa/scenes/<scene>/objects``.

Replies come in the encoding of the query (msgpack or JSON), so a generic Zenoh tool can
send JSON; ``tapa_shared.bus.Service`` does the decoding, validation and error replies. A client that
attaches a request id to its query and puts ``tapa/cancel/<that id>`` cancels the job it asked for;
one that also holds the liveliness token ``tapa/caller/<that id>`` has its job cancelled when it goes
away (the record says so: "its Zenoh client went away").
"""

from __future__ import annotations

import threading

from tapa_shared import cancel, keys
from tapa_shared.bus import Emit, Service
from tapa_shared.schemas import (
    ExploreReply,
    ExploreRequest,
    GatewayPlanReply,
    GatewayPlanRequest,
    Progress,
    SceneObjectsReply,
    SceneObjectsRequest,
)

from .config import GatewayConfig
from .jobs import JobManager


def _why(reason: str) -> str:
    """What a job's record says when its Zenoh client's request was cancelled for ``reason``."""
    return "its Zenoh client went away" if reason == cancel.CALLER_GONE else "its Zenoh client cancelled it"


def serve(service: Service, manager: JobManager, config: GatewayConfig) -> None:
    def relay(request: GatewayPlanRequest | ExploreRequest, emit: Emit) -> GatewayPlanReply | ExploreReply:
        job = manager.submit(request)
        # A client that put tapa/cancel/<the id it attached>, or whose token tapa/caller/<that id> went, cancels
        # its job (off Zenoh's thread: a store write).
        scope = cancel.current()
        forget = (
            scope.on_cancel(
                lambda: threading.Thread(
                    target=manager.cancel_quietly, args=(job.id, _why(scope.reason)), daemon=True
                ).start()
            )
            if scope is not None and scope.request_id is not None
            else None
        )
        try:
            for event in job.stream():
                if isinstance(event, Progress):
                    emit(event)
            return job.outcome()
        finally:
            if forget is not None:
                forget()

    def scene_objects(request: SceneObjectsRequest, scene: str) -> SceneObjectsReply:
        return manager.scene_objects(scene).reply()

    # Each waiting client holds a worker while its job runs; the job queue bounds the work itself.
    for endpoint in (keys.GATEWAY_PLAN, keys.GATEWAY_EXPLORE):
        service.serve(endpoint, relay, workers=config.zenoh_waiters, queue_size=config.zenoh_waiters)
    # A single SQLite read: the Service's default worker and queue.
    service.serve(keys.SCENE_OBJECTS, scene_objects)
