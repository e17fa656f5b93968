"""Plan jobs: accepted (recorded), queued, orchestrated explore -> detect -> plan, streamed.

Zenoh and HTTP clients share one ``JobManager``: a job runs on a worker thread whatever
happens to the client that asked, so a client that disconnects mid-stream still gets its
plan stored; each client reads only its own job's event list, so streams never mix.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field

import msgspec
import zenoh

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ErrorReply,
    ExploreReply,
    ExploreRequest,
    GatewayPlanReply,
    GatewayPlanRequest,
    PlanReply,
    PlanRequest,
    Progress,
)

from .config import GatewayConfig
from .store import Store

log = logging.getLogger("tapa.gateway")

Event = Progress | GatewayPlanReply | ExploreReply | ErrorReply
SERVICE_OF_KEY = {keys.EXPLORER_EXPLORE: "explorer", keys.PLANNER_PLAN: "planner"}


@dataclass
class Job:
    id: str
    request: GatewayPlanRequest | ExploreRequest
    events: list[Event] = field(default_factory=list)
    done: bool = False
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def push(self, event: Event, final: bool = False) -> None:
        with self._cond:
            self.events.append(event)
            self.done = self.done or final
            self._cond.notify_all()

    def stream(self, timeout: float | None = None) -> Iterator[Event]:
        """Every event of this job from the first, blocking until the final one."""
        seen = 0
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            with self._cond:
                while seen >= len(self.events) and not self.done:
                    left = None if deadline is None else deadline - time.monotonic()
                    if left is not None and left <= 0:
                        raise TapaError(ErrorCode.TIMEOUT, f"job {self.id} did not finish in time")
                    self._cond.wait(left)
                batch = self.events[seen:]
                seen = len(self.events)
                finished = self.done and seen == len(self.events)
            yield from batch
            if finished:
                return

    def result(self, timeout: float | None = None) -> Event:
        *_, last = self.stream(timeout)
        return last


class JobManager:
    KEEP_FINISHED = 1000

    def __init__(self, session: zenoh.Session, store: Store, config: GatewayConfig):
        self.session = session
        self.store = store
        self.config = config
        self.live = bus.LiveSet(session)
        self._queue: queue.Queue[Job] = queue.Queue(maxsize=config.queue_size)
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._work, name=f"gateway-job-{n}", daemon=True) for n in range(config.workers)
        ]
        for t in self._threads:
            t.start()

    # --- submitting ------------------------------------------------------------------

    def submit(self, request: GatewayPlanRequest | ExploreRequest) -> Job:
        if isinstance(request, GatewayPlanRequest):
            self._check_plan_request(request)
        job = Job(id=uuid.uuid4().hex[:16], request=request)
        if self._queue.full():
            raise TapaError(ErrorCode.BUSY, f"gateway is busy: {self._queue.maxsize} requests queued, retry later")
        if isinstance(request, GatewayPlanRequest):
            self.store.accept(job.id, request.instruction, request.scene, msgspec.to_builtins(request))
        with self._lock:
            self._jobs[job.id] = job
        try:
            self._queue.put_nowait(job)
        except queue.Full:
            self._fail(job, TapaError(ErrorCode.BUSY, "gateway is busy, retry later"))
            raise TapaError(ErrorCode.BUSY, "gateway is busy, retry later") from None
        return job

    def _check_plan_request(self, request: GatewayPlanRequest) -> None:
        # The schema bounds each field; what spans fields is checked here.
        if request.objects is None and request.scene is None:
            raise TapaError(ErrorCode.INVALID, "give a 'scene' to explore or an 'objects' list to plan with")

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            return self._jobs.get(job_id)

    # --- running ---------------------------------------------------------------------

    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                job = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                if isinstance(job.request, GatewayPlanRequest):
                    self._run_plan(job)
                else:
                    self._run_explore(job)
            except TapaError as exc:
                self._fail(job, exc)
            except Exception as exc:  # never lose a job to a bug: record it as failed
                log.exception("job %s failed", job.id)
                self._fail(job, TapaError(ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}"))
            finally:
                self._forget_old()

    def _forget_old(self) -> None:
        # Recent jobs stay in memory for late stream readers; the store keeps every job for good.
        with self._lock:
            finished = [j for j in self._jobs.values() if j.done]
            for job in finished[: max(0, len(finished) - self.KEEP_FINISHED)]:
                del self._jobs[job.id]

    def _fail(self, job: Job, exc: TapaError) -> None:
        if isinstance(job.request, GatewayPlanRequest):
            self.store.update(job.id, status="failed", error_code=str(exc.code), error_message=exc.message)
        job.push(ErrorReply(code=str(exc.code), message=exc.message, details=exc.details), final=True)

    def require(self, service: str) -> None:
        if not self.live.instances(service):
            raise TapaError(
                ErrorCode.UNAVAILABLE,
                f"the {service} service is not running (no liveliness token under tapa/alive/{service}/); "
                "start it or run 'tapa up'",
                {"service": service},
            )

    def _call(self, key: str, message, reply_type, timeout: float, job: Job, deadline: float):
        """Request with retries while the callee answers busy, until the job's deadline."""
        service = SERVICE_OF_KEY[key]
        backoff = 0.2
        while True:
            self.require(service)
            try:
                return bus.request(self.session, key, message, reply_type, timeout=timeout, on_progress=job.push)
            except TapaError as exc:
                if exc.code != ErrorCode.BUSY or time.monotonic() + backoff > deadline:
                    if exc.code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT):
                        exc.details.setdefault("service", service)
                    raise
            time.sleep(backoff)
            backoff = min(backoff * 2, 2.0)

    def _explore(self, request: ExploreRequest, job: Job, deadline: float) -> ExploreReply:
        job.push(Progress(stage="exploring", message=f"exploring {request.scene} ({request.strategy})"))
        reply = self._call(keys.EXPLORER_EXPLORE, request, ExploreReply, self.config.explore_timeout_s, job, deadline)
        names = [o.name for o in reply.objects]
        self.store.save_scene_objects(
            request.scene, request.strategy, msgspec.to_builtins(request.params), names, msgspec.to_builtins(reply)
        )
        return reply

    def _run_explore(self, job: Job) -> None:
        deadline = time.monotonic() + self.config.explore_timeout_s
        job.push(self._explore(job.request, job, deadline), final=True)

    def _run_plan(self, job: Job) -> None:
        req: GatewayPlanRequest = job.request
        started = time.monotonic()
        deadline = started + self.config.explore_timeout_s + self.config.plan_timeout_s
        self.store.update(job.id, status="running")
        timings: dict[str, float] = {}
        explore: ExploreReply | None = None
        if req.objects is not None:
            objects = list(dict.fromkeys(req.objects))
        else:
            stored = None if req.refresh else self.store.latest_scene_objects(req.scene)
            ttl = self.config.objects_ttl_s
            if stored is not None and (ttl <= 0 or time.time() - stored.created_at <= ttl):
                objects = stored.objects
                job.push(
                    Progress(
                        stage="objects",
                        message=f"reusing the stored object list of {req.scene}",
                        data={"strategy": stored.strategy, "count": len(objects)},
                    )
                )
            else:
                t0 = time.monotonic()
                explore = self._explore(
                    ExploreRequest(scene=req.scene, strategy=req.strategy, params=req.params), job, deadline
                )
                timings["explore_s"] = time.monotonic() - t0
                objects = [o.name for o in explore.objects]
            if not objects:
                raise TapaError(ErrorCode.INVALID, f"no objects were found in {req.scene}: nothing to plan with")
        self.store.update(job.id, objects=objects)
        job.push(Progress(stage="planning", message="planning", data={"objects": objects}))
        t0 = time.monotonic()
        plan: PlanReply = self._call(
            keys.PLANNER_PLAN,
            PlanRequest(instruction=req.instruction, objects=objects, options=req.options),
            PlanReply,
            self.config.plan_timeout_s,
            job,
            deadline,
        )
        timings["plan_s"] = time.monotonic() - t0
        timings["total_s"] = time.monotonic() - started
        reply = GatewayPlanReply(
            request_id=job.id, scene=req.scene, objects=objects, plan=plan, explore=explore, timings=timings
        )
        self.store.update(
            job.id, status="done", plan=msgspec.to_builtins(reply), model=plan.model, seed=plan.seed, timings=timings
        )
        job.push(reply, final=True)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self.live.close()
