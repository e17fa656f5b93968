"""The gateway's HTTP API (FastAPI): the same jobs as the Zenoh API, plus the web page.

Request bodies are decoded by the project's msgspec schemas (one source of truth); their
JSON Schemas are put into the OpenAPI document so generated clients and fuzzers see them.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import msgspec
from fastapi import FastAPI, Query, Request
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from tapa_shared import bus, codec, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ErrorReply,
    ExploreParams,
    ExploreReply,
    ExploreRequest,
    FrameReply,
    FrameRequest,
    GatewayPlanReply,
    GatewayPlanRequest,
    MapReply,
    MapRequest,
    Message,
    Pose,
    Progress,
    ScenesReply,
    ScenesRequest,
    Strategy,
    TruthReply,
    TruthRequest,
)

from .config import GatewayConfig
from .jobs import Job, JobManager

WEB_DIR = Path(__file__).parent / "web"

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
    ErrorCode.INTERNAL: 500,
}
# Part of the room itself, never a detection target (the simulator's vocabulary leaves it out too).
STRUCTURAL = {"Floor"}
# A code the gateway does not know came from a service behind it.
UNKNOWN_CODE_STATUS = 502

_ERROR = {
    "description": "Error",
    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorReply"}}},
}
COMMON_ERRORS: dict[int | str, dict[str, Any]] = {
    status: _ERROR for status in (400, 401, 404, 413, 415, 422, 500, 502, 503, 504)
}


class ExploreBody(Message):
    strategy: Strategy = "blockwise"
    params: ExploreParams = msgspec.field(default_factory=ExploreParams)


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


def create_app(manager: JobManager, config: GatewayConfig) -> FastAPI:
    app = FastAPI(
        title="TaPA gateway",
        version="1.0.0",
        description="Embodied task planning: explore a scene, detect its objects, plan with grounded targets.",
    )
    session = manager.session

    @app.exception_handler(TapaError)
    async def _tapa_error(_: Request, exc: TapaError) -> JSONResponse:
        return error_response(exc)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0]
        field = ".".join(str(part) for part in first.get("loc", ())[1:])
        return error_response(
            TapaError(ErrorCode.INVALID, f"{field or 'request'}: {first.get('msg', 'invalid')}", {"field": field})
        )

    @app.middleware("http")
    async def _guard(request: Request, call_next):
        if config.api_token and request.url.path.startswith("/v1/"):
            if request.headers.get("authorization", "") != f"Bearer {config.api_token}":
                return error_response(
                    TapaError(ErrorCode.UNAUTHORIZED, "missing or wrong API token (Authorization: Bearer)")
                )
        length = request.headers.get("content-length")
        if length and length.isdigit() and int(length) > config.max_request_bytes:
            return error_response(TapaError(ErrorCode.TOO_LARGE, f"request body over {config.max_request_bytes} bytes"))
        return await call_next(request)

    async def decode_body(request: Request, kind):
        ctype = request.headers.get("content-type", "application/json").split(";")[0].strip().lower()
        if ctype not in ("application/json", ""):
            raise TapaError(ErrorCode.UNSUPPORTED_ENCODING, f"content type {ctype!r} is not supported: send JSON")
        data = await request.body()
        if len(data) > config.max_request_bytes:
            raise TapaError(ErrorCode.TOO_LARGE, f"request body over {config.max_request_bytes} bytes")
        if not data.strip():
            raise TapaError(ErrorCode.MALFORMED, "request body is empty: send a JSON object")
        try:
            raw = msgspec.json.decode(data)
        except msgspec.DecodeError as exc:
            raise TapaError(ErrorCode.MALFORMED, f"request body is not valid JSON: {exc}") from None
        if not isinstance(raw, dict):
            raise TapaError(ErrorCode.INVALID, "request body must be a JSON object")
        if issubclass(kind, Message):
            raw.setdefault("v", 1)  # HTTP clients may leave the schema version out
        return codec.decode(msgspec.json.encode(raw), kind, "json", config.max_request_bytes)

    def job_events(job: Job):
        for event in job.stream():
            yield {"event": event.__class__.__name__, "data": codec.encode(event, "json").decode()}

    async def finish(job: Job, status: int = 200) -> JSONResponse:
        final = await run_in_threadpool(job.result)
        if isinstance(final, ErrorReply):
            return error_response(TapaError(final.code, final.message, final.details))
        return JSONResponse(msgspec.to_builtins(final), status_code=status)

    plan_responses = _ok("GatewayPlanReply")
    plan_responses[200]["content"]["text/event-stream"] = {}  # with ?stream=true
    plan_responses[202] = {"description": "Accepted (?wait=false): the id and links to poll or stream"}

    @app.post(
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
        plan_request = await decode_body(request, GatewayPlanRequest)
        job = manager.submit(plan_request)
        if stream:
            return EventSourceResponse(job_events(job))
        if not wait:
            return JSONResponse(
                {
                    "id": job.id,
                    "status": "accepted",
                    "links": {"self": f"/v1/plans/{job.id}", "events": f"/v1/plans/{job.id}/events"},
                },
                status_code=202,
            )
        return await finish(job)

    @app.get(
        "/v1/plans/{plan_id}",
        responses={200: {"description": "The stored request"}, **COMMON_ERRORS},
        summary="A plan request as stored",
    )
    async def get_plan(plan_id: str):
        row = manager.store.get(plan_id)
        if row is None:
            raise TapaError(ErrorCode.NOT_FOUND, f"no plan request with id {plan_id!r}")
        return JSONResponse(row)

    @app.get(
        "/v1/plans/{plan_id}/events",
        responses={200: {"description": "Server-sent events", "content": {"text/event-stream": {}}}, **COMMON_ERRORS},
        summary="Progress events of a plan",
    )
    async def plan_events(plan_id: str):
        job = manager.get(plan_id)
        if job is None:
            row = manager.store.get(plan_id)
            if row is None:
                raise TapaError(ErrorCode.NOT_FOUND, f"no plan request with id {plan_id!r}")
            final = row["plan"] or {"code": row["error_code"], "message": row["error_message"]}

            def stored():
                yield {
                    "event": "GatewayPlanReply" if row["plan"] else "ErrorReply",
                    "data": msgspec.json.encode(final).decode(),
                }

            return EventSourceResponse(stored())
        return EventSourceResponse(job_events(job))

    @app.get("/v1/history", responses={200: {"description": "Recent plan requests"}, **COMMON_ERRORS})
    async def history(limit: int = Query(20, ge=1, le=1000)):
        return JSONResponse(manager.store.history(limit))

    @app.get("/v1/scenes", responses=_ok("ScenesReply"), summary="Scenes the simulator offers")
    async def scenes():
        manager.require("sim")
        reply = await run_in_threadpool(bus.request, session, keys.SIM_SCENES, ScenesRequest(), ScenesReply, 10.0)
        return JSONResponse(msgspec.to_builtins(reply))

    @app.post(
        "/v1/scenes/{scene}/explore",
        responses=_ok("ExploreReply"),
        openapi_extra=_body("ExploreBody"),
        summary="Explore a scene and store its object list",
    )
    async def explore(request: Request, scene: str = SCENE):
        body = await decode_body(request, ExploreBody)
        job = manager.submit(ExploreRequest(scene=scene, strategy=body.strategy, params=body.params))
        return await finish(job)

    @app.get(
        "/v1/scenes/{scene}/objects",
        responses={200: {"description": "The latest object list"}, **COMMON_ERRORS},
        summary="The latest stored object list of a scene",
    )
    async def scene_objects(scene: str = SCENE):
        stored = manager.store.latest_scene_objects(scene)
        if stored is None:
            raise TapaError(ErrorCode.NOT_FOUND, f"no object list stored for {scene} yet: explore it first")
        return JSONResponse(
            {
                "scene": scene,
                "strategy": stored.strategy,
                "objects": stored.objects,
                "created_at": stored.created_at,
                "poses": stored.explore.get("poses", []),
            }
        )

    @app.get(
        "/v1/scenes/{scene}/truth",
        responses={200: {"description": "Ground-truth object types"}, **COMMON_ERRORS},
        summary="Ground-truth object types of a scene (evaluation and display only)",
    )
    async def scene_truth(scene: str = SCENE):
        manager.require("sim")
        reply = await run_in_threadpool(bus.request, session, keys.sim_truth(scene), TruthRequest(), TruthReply, 10.0)
        return JSONResponse(
            {"scene": scene, "room": reply.room, "types": sorted({o.object_type for o in reply.objects} - STRUCTURAL)}
        )

    @app.get(
        "/v1/scenes/{scene}/map.png",
        responses={200: {"description": "Top-down map", "content": {"image/png": {}}}, **COMMON_ERRORS},
        summary="Map with the last exploration's poses",
    )
    async def scene_map(scene: str = SCENE):
        manager.require("sim")
        stored = manager.store.latest_scene_objects(scene)
        poses = msgspec.convert(stored.explore.get("poses", []), list[Pose]) if stored else []
        reply = await run_in_threadpool(
            bus.request, session, keys.sim_map(scene), MapRequest(poses=poses), MapReply, 30.0
        )
        return Response(reply.image.data, media_type="image/png")

    @app.get(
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
        manager.require("sim")
        request = FrameRequest(
            pose=Pose(x=x, z=z, rotation=rotation, horizon=horizon),
            width=320,
            height=240,
            include=["rgb"],
            encoding="jpeg",
        )
        reply = await run_in_threadpool(bus.request, session, keys.sim_frame(scene), request, FrameReply, 30.0)
        return Response(reply.rgb.data, media_type="image/jpeg")

    @app.get("/healthz", responses={200: {"description": "Which services are alive"}, **COMMON_ERRORS})
    async def healthz():
        alive = {s: manager.live.instances(s) for s in ("router", "sim", "detector", "explorer", "planner")}
        status = "ok" if all(alive.values()) else "degraded"
        return JSONResponse({"status": status, "services": alive})

    @app.get("/", include_in_schema=False)
    async def index():
        return FileResponse(WEB_DIR / "index.html")

    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        from fastapi.openapi.utils import get_openapi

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

    app.openapi = openapi  # type: ignore[method-assign]
    return app
