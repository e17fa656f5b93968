"""The gateway's HTTP API (FastAPI): the same jobs as the Zenoh API, plus the web page.

One router per resource (plans and their history, scenes, health, the web page). Request
bodies are decoded by the project's msgspec schemas (one source of truth); their JSON
Schemas are put into the OpenAPI document so generated clients and fuzzers see them.
Calls to the simulator go through the job manager's ``Client`` (the endpoints' timeouts and
retries), on a thread so that the event loop never waits on Zenoh.
"""

from __future__ import annotations

import asyncio
import hmac
import re
import threading
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from pathlib import Path
from typing import Any

import msgspec
from fastapi import APIRouter, FastAPI, Query, Request
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from tapa_shared import codec, keys
from tapa_shared.endpoint import Endpoint
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ErrorReply,
    ExploreParams,
    ExploreReply,
    ExploreRequest,
    FrameRequest,
    GatewayPlanReply,
    GatewayPlanRequest,
    MapRequest,
    Message,
    Pose,
    Progress,
    ScenesReply,
    ScenesRequest,
    Strategy,
    TruthRequest,
)

from .config import GatewayConfig
from .jobs import Job, JobManager, PlanJob
from .store import OPEN_STATUSES

WEB_DIR = Path(__file__).parent / "web"
CallNext = Callable[[Request], Awaitable[Response]]

STATUS_OF_CODE = {
    ErrorCode.MALFORMED: 400,
    ErrorCode.UNAUTHORIZED: 401,
    ErrorCode.INVALID: 422,
    ErrorCode.VERSION: 422,
    ErrorCode.TOO_LARGE: 413,
    ErrorCode.UNSUPPORTED_ENCODING: 415,
    ErrorCode.UNKNOWN_SCENE: 404,
    ErrorCode.NOT_FOUND: 404,
    ErrorCode.UNREACHABLE: 422,
    ErrorCode.BUSY: 503,
    ErrorCode.UNAVAILABLE: 503,
    ErrorCode.TIMEOUT: 504,
    ErrorCode.BAD_IMAGE: 422,
    ErrorCode.BAD_MODEL: 422,
    ErrorCode.UNKNOWN_ACTION: 422,
    ErrorCode.CANCELLED: 409,
    ErrorCode.FINISHED: 409,
    ErrorCode.INTERNAL: 500,
}
# Part of the room itself, never a detection target (the simulator's vocabulary leaves it out too).
STRUCTURAL = {"Floor"}
# A code the gateway does not know came from a service behind it.
UNKNOWN_CODE_STATUS = 502
# What /healthz reports on: the gateway's own token says nothing about what it needs.
HEALTH_SERVICES = ("router", "sim", "detector", "explorer", "planner")

_ERROR = {
    "description": "Error",
    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorReply"}}},
}
COMMON_ERRORS: dict[int | str, dict[str, Any]] = {
    status: _ERROR for status in (400, 401, 404, 409, 413, 415, 422, 500, 502, 503, 504)
}


class ExploreBody(Message):
    strategy: Strategy = "blockwise"
    params: ExploreParams = msgspec.field(default_factory=ExploreParams)


# An id is one chunk of a key (it travels as tapa/cancel/<id>).
PLAN_ID = PathParam(..., min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$", description="a plan request's id")
SCENE = PathParam(..., min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$", description="e.g. FloorPlan201")


def _schema_ref(name: str) -> dict[str, Any]:
    return {"$ref": f"#/components/schemas/{name}"}


def _body(name: str) -> dict[str, Any]:
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": _schema_ref(name)}}}}


def _ok(name: str, status: int = 200, description: str = "OK") -> dict[int | str, dict[str, Any]]:
    return {
        status: {"description": description, "content": {"application/json": {"schema": _schema_ref(name)}}},
        **COMMON_ERRORS,
    }


def error_response(exc: TapaError) -> JSONResponse:
    status = STATUS_OF_CODE.get(exc.code, UNKNOWN_CODE_STATUS)
    body = msgspec.to_builtins(codec.error_reply(exc))
    match = re.search(r"at `\$\.([^`]+)`", exc.message)
    if match:
        body["details"] = {**body["details"], "field": match.group(1)}
    return JSONResponse(body, status_code=status)


async def decode_body(request: Request, kind: type, max_bytes: int) -> Any:
    """The JSON body as ``kind``; every way it can be wrong is a ``TapaError`` with its code.

    The content type must be said: a web page elsewhere can make a browser post a form or
    text/plain without asking, never application/json, so this is what keeps other sites out.
    """
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype != "application/json":
        raise TapaError(
            ErrorCode.UNSUPPORTED_ENCODING,
            f"content type {ctype or '(none)'!r} is not supported: send JSON with Content-Type: application/json",
        )
    data = bytearray()
    async for chunk in request.stream():  # counted as it comes: a body need not say its length
        data += chunk
        if len(data) > max_bytes:
            raise TapaError(ErrorCode.TOO_LARGE, f"request body over {max_bytes} bytes")
    if not data.strip():
        raise TapaError(ErrorCode.MALFORMED, "request body is empty: send a JSON object")
    return codec.decode(bytes(data), kind, "json", max_bytes)  # a body without "v" is the current version


def _cancel_later(manager: JobManager, job: Job, reason: str) -> None:
    # A store write (up to its busy timeout): never on the event loop, and nobody waits for it.
    threading.Thread(target=manager.cancel_quietly, args=(job.id, reason), daemon=True).start()


async def _job_events(job: Job, manager: JobManager | None = None) -> AsyncIterator[dict[str, str]]:
    """The job's events as SSE; with ``manager``, a stream closed before the final event cancels the job
    (the creator's own stream: nobody else waits for it)."""
    # Async: a client waiting on its stream holds no worker thread (forty such would stall every route).
    finished = False
    try:
        async for event in job.astream():
            yield {"event": event.__class__.__name__, "data": codec.encode(event, "json").decode()}
        finished = True
    finally:
        if manager is not None and not finished and not job.done:
            _cancel_later(manager, job, "its HTTP client closed the event stream")


async def _disconnected(request: Request) -> None:
    """Return once the client has gone (the body is read: what comes next is the disconnect)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


async def _finish(job: Job, request: Request, manager: JobManager) -> Response:
    """The job's outcome; a client that disconnects before it comes cancels the job (it waited for it alone)."""
    outcome = asyncio.ensure_future(job.aoutcome())
    gone = asyncio.ensure_future(_disconnected(request))
    answered = False
    try:
        await asyncio.wait({outcome, gone}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        answered = outcome.done()
        left = gone.done() and not gone.cancelled()  # not a server shutting down: the client itself left
        gone.cancel()
        if not answered:
            outcome.cancel()
            if left and not job.done:
                _cancel_later(manager, job, "its HTTP client disconnected before the answer")
    if not answered:
        return Response(status_code=499)  # nobody is there to read it
    return JSONResponse(msgspec.to_builtins(outcome.result()))


def _plans(manager: JobManager, config: GatewayConfig) -> APIRouter:
    """Plan requests: create (wait, stream or accept), read as stored, follow, list."""
    router = APIRouter()
    plan_responses = _ok("GatewayPlanReply")
    plan_responses[200]["content"]["text/event-stream"] = {}  # with ?stream=true
    plan_responses[202] = {"description": "Accepted (?wait=false): the id and links to poll or stream"}

    @router.post(
        "/v1/plans",
        responses=plan_responses,
        openapi_extra=_body("GatewayPlanRequest"),
        summary="Plan for an instruction",
    )
    async def create_plan(
        request: Request,
        wait: bool = Query(True, description="Wait for the plan."),
        stream: bool = Query(False, description="Stream progress as server-sent events."),
    ):
        # Submitting writes to SQLite (up to its busy timeout): off the event loop.
        job = await run_in_threadpool(
            manager.submit, await decode_body(request, GatewayPlanRequest, config.max_request_bytes)
        )
        if stream:
            return EventSourceResponse(_job_events(job, manager))
        if not wait:
            return JSONResponse(
                {
                    "id": job.id,
                    "status": "accepted",
                    "links": {"self": f"/v1/plans/{job.id}", "events": f"/v1/plans/{job.id}/events"},
                },
                status_code=202,
            )
        return await _finish(job, request, manager)

    def stored_plan(plan_id: str) -> dict[str, Any]:
        row = manager.store.get(plan_id)
        if row is None:
            raise TapaError(ErrorCode.NOT_FOUND, f"no plan request with id {plan_id!r}")
        return row

    @router.get(
        "/v1/plans/{plan_id}",
        responses={200: {"description": "The stored request"}, **COMMON_ERRORS},
        summary="A plan request as stored",
    )
    async def get_plan(plan_id: str):
        return JSONResponse(stored_plan(plan_id))

    @router.get(
        "/v1/plans/{plan_id}/events",
        responses={200: {"description": "Server-sent events", "content": {"text/event-stream": {}}}, **COMMON_ERRORS},
        summary="Progress events of a plan",
    )
    async def plan_events(plan_id: str):
        job = manager.get(plan_id)
        if job is not None:
            return EventSourceResponse(_job_events(job))
        # Gone from memory (an earlier gateway, or long ago): its one final event, from the store.
        row = stored_plan(plan_id)
        final = row["plan"] or {"code": row["error_code"], "message": row["error_message"]}

        def stored() -> Iterator[dict[str, str]]:
            yield {
                "event": "GatewayPlanReply" if row["plan"] else "ErrorReply",
                "data": msgspec.json.encode(final).decode(),
            }

        return EventSourceResponse(stored())

    def cancel_plan_now(plan_id: str) -> dict[str, Any]:
        job = manager.get(plan_id)
        if isinstance(job, PlanJob):
            manager.cancel(plan_id, "cancelled over HTTP (DELETE /v1/plans/{id})")
        row = stored_plan(plan_id)
        if row["status"] == "cancelled":  # now or before: the same answer (DELETE is idempotent)
            return row
        state = "still open in no worker of this gateway" if row["status"] in OPEN_STATUSES else "ended"
        raise TapaError(
            ErrorCode.FINISHED,
            f"plan request {plan_id!r} is {row['status']} ({state}): only a queued or running request can be cancelled",
            {"id": plan_id, "status": row["status"]},
        )

    @router.delete(
        "/v1/plans/{plan_id}",
        responses={200: {"description": "The stored request, now cancelled"}, **COMMON_ERRORS},
        summary="Cancel a queued or running plan request",
    )
    async def cancel_plan(plan_id: str = PLAN_ID):
        # A store write (up to its busy timeout): off the event loop.
        return JSONResponse(await run_in_threadpool(cancel_plan_now, plan_id))

    @router.get("/v1/history", responses={200: {"description": "Recent plan requests"}, **COMMON_ERRORS})
    async def history(limit: int = Query(20, ge=1, le=1000)):
        return JSONResponse(manager.store.history(limit))

    return router


def _scenes(manager: JobManager, config: GatewayConfig) -> APIRouter:
    """Scenes: the simulator's list, exploring one, its stored objects, ground truth, map and views."""
    router = APIRouter()

    async def sim(endpoint: Endpoint, message: Message, **parts: str) -> Any:
        manager.client.require("sim")
        return await run_in_threadpool(manager.client.call, endpoint, message, **parts)

    @router.get("/v1/scenes", responses=_ok("ScenesReply"), summary="Scenes the simulator offers")
    async def scenes():
        return JSONResponse(msgspec.to_builtins(await sim(keys.SIM_SCENES, ScenesRequest())))

    @router.post(
        "/v1/scenes/{scene}/explore",
        responses=_ok("ExploreReply"),
        openapi_extra=_body("ExploreBody"),
        summary="Explore a scene and store its object list",
    )
    async def explore(request: Request, scene: str = SCENE):
        body = await decode_body(request, ExploreBody, config.max_request_bytes)
        explore = ExploreRequest(scene=scene, strategy=body.strategy, params=body.params)
        return await _finish(await run_in_threadpool(manager.submit, explore), request, manager)

    @router.get(
        "/v1/scenes/{scene}/objects",
        responses={200: {"description": "The latest object list"}, **COMMON_ERRORS},
        summary="The latest stored object list of a scene",
    )
    async def scene_objects(scene: str = SCENE):
        stored = manager.scene_objects(scene)
        reply = msgspec.structs.asdict(stored.reply())
        del reply["v"]  # the HTTP document never carried the schema version
        return JSONResponse({**reply, "poses": stored.explore.get("poses", [])})

    @router.get(
        "/v1/scenes/{scene}/truth",
        responses={200: {"description": "Ground-truth object types"}, **COMMON_ERRORS},
        summary="Ground-truth object types of a scene (evaluation and display only)",
    )
    async def scene_truth(scene: str = SCENE):
        reply = await sim(keys.SIM_TRUTH, TruthRequest(), scene=scene)
        return JSONResponse(
            {"scene": scene, "room": reply.room, "types": sorted({o.object_type for o in reply.objects} - STRUCTURAL)}
        )

    @router.get(
        "/v1/scenes/{scene}/map.png",
        responses={200: {"description": "Top-down map", "content": {"image/png": {}}}, **COMMON_ERRORS},
        summary="Map with the last exploration's poses",
    )
    async def scene_map(scene: str = SCENE):
        stored = manager.store.latest_scene_objects(scene)
        poses = msgspec.convert(stored.explore.get("poses", []), list[Pose]) if stored else []
        reply = await sim(keys.SIM_MAP, MapRequest(poses=poses), scene=scene)
        return Response(reply.image.data, media_type="image/png")

    @router.get(
        "/v1/scenes/{scene}/view.jpg",
        responses={200: {"description": "A rendered view", "content": {"image/jpeg": {}}}, **COMMON_ERRORS},
        summary="The camera view at a pose",
    )
    async def scene_view(
        scene: str = SCENE,
        x: float = Query(..., ge=-100, le=100),
        z: float = Query(..., ge=-100, le=100),
        rotation: float = Query(0.0, ge=-360, le=720),
        horizon: float = Query(0.0, ge=-90, le=90),
    ):
        request = FrameRequest(
            pose=Pose(x=x, z=z, rotation=rotation, horizon=horizon),
            width=320,
            height=240,
            include=["rgb"],
            encoding="jpeg",
        )
        reply = await sim(keys.SIM_FRAME, request, scene=scene)
        return Response(reply.rgb.data, media_type="image/jpeg")

    return router


def _health(manager: JobManager) -> APIRouter:
    router = APIRouter()

    @router.get("/healthz", responses={200: {"description": "Which services are alive"}, **COMMON_ERRORS})
    async def healthz():
        alive = {s: manager.client.instances(s) for s in HEALTH_SERVICES}
        status = "ok" if all(alive.values()) else "degraded"
        return JSONResponse({"status": status, "services": alive})

    return router


def _web() -> APIRouter:
    router = APIRouter()

    @router.get("/", include_in_schema=False)
    async def index():
        return FileResponse(WEB_DIR / "index.html")

    return router


def _guard(config: GatewayConfig) -> Callable[[Request, CallNext], Awaitable[Response]]:
    """The API token and the body size, checked before a route reads anything."""

    async def guard(request: Request, call_next: CallNext) -> Response:
        if config.api_token and request.url.path.startswith("/v1/"):
            scheme, _, token = request.headers.get("authorization", "").partition(" ")
            # The scheme is case-insensitive (RFC 9110); the token is compared in constant time.
            if scheme.lower() != "bearer" or not hmac.compare_digest(token.strip().encode(), config.api_token.encode()):
                return error_response(
                    TapaError(ErrorCode.UNAUTHORIZED, "missing or wrong API token (Authorization: Bearer)")
                )
        length = request.headers.get("content-length")
        if length and length.isdigit() and int(length) > config.max_request_bytes:
            return error_response(TapaError(ErrorCode.TOO_LARGE, f"request body over {config.max_request_bytes} bytes"))
        return await call_next(request)

    return guard


async def _tapa_error(_: Request, exc: TapaError) -> JSONResponse:
    return error_response(exc)


async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
    first = exc.errors()[0]
    field = ".".join(str(part) for part in first.get("loc", ())[1:])
    return error_response(
        TapaError(ErrorCode.INVALID, f"{field or 'request'}: {first.get('msg', 'invalid')}", {"field": field})
    )


def _openapi(app: FastAPI) -> Callable[[], dict[str, Any]]:
    """FastAPI's document plus the msgspec schemas of the bodies the routes decode themselves."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        _, defs = msgspec.json.schema_components(
            [GatewayPlanRequest, GatewayPlanReply, ExploreBody, ExploreReply, ScenesReply, ErrorReply, Progress],
            ref_template="#/components/schemas/{name}",
        )
        for name in ("GatewayPlanRequest", "ExploreBody"):  # clients may leave the type tag out
            defs[name]["required"] = [f for f in defs[name].get("required", []) if f != "type"]
        schema.setdefault("components", {}).setdefault("schemas", {}).update(defs)
        app.openapi_schema = schema
        return schema

    return openapi


def create_app(manager: JobManager, config: GatewayConfig) -> FastAPI:
    app = FastAPI(
        title="TaPA gateway",
        version="1.0.0",
        description="Embodied task planning: explore a scene, detect its objects, plan with grounded targets.",
    )
    app.add_exception_handler(TapaError, _tapa_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.middleware("http")(_guard(config))
    for router in (_plans(manager, config), _scenes(manager, config), _health(manager), _web()):
        app.include_router(router)
    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")
    app.openapi = _openapi(app)  # type: ignore[method-assign]
    return app
