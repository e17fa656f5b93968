"""One exploration: reachable points -> strategy -> views -> sim frames -> detectors -> fused list.

Talks to the simulator and the detector replicas over the bus only. Views run on a worker
pool (render on the sim, detect on the least-loaded replica); results are keyed by frame id
so a frame is counted once whatever retries happened, and an exploration either has every
frame detected or fails with a clear error.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import from_image
from tapa_shared.schemas import (
    DetectReply,
    DetectRequest,
    ExploreReply,
    ExploreRequest,
    FrameReply,
    FrameRequest,
    Pose,
    Progress,
    ReachableReply,
    ReachableRequest,
    ViewRecord,
    VocabularyReply,
    VocabularyRequest,
)

from . import fusion, strategies
from .config import ExplorerConfig
from .dispatch import ReplicaPool
from .geometry import Point3, locate

log = logging.getLogger("tapa.explorer")


@dataclass
class ViewResult:
    index: int
    point: int
    pose: Pose
    frame: FrameReply
    detect: DetectReply
    replica: str
    attempts: int
    render_s: float
    detect_s: float
    locations: list[Point3 | None] | None = None


OnView = Callable[[ViewResult], None]


def locations_of(frame: FrameReply, detections, config: ExplorerConfig) -> list[Point3 | None] | None:
    """Room position of each detection, from the frame's depth (None without depth)."""
    if frame.depth is None:
        return None
    depth = from_image(frame.depth)[:, :, 0]
    return [locate(d.box, depth, frame.pose, config.fov, config.camera_height) for d in detections]


def frame_id(request: ExploreRequest, index: int) -> str:
    p = request.params
    return f"{request.scene}:{request.strategy}:g{p.grid:g}:d{p.rotation}:h{p.horizon:g}:s{p.seed}:{index:05d}"


class Explorer:
    def __init__(self, session, config: ExplorerConfig, pool: ReplicaPool | None = None):
        self.session = session
        self.config = config
        self.pool = pool or ReplicaPool(session, config.detect_timeout_s, config.wait_detectors_s, config.max_attempts)
        self._vocabulary: dict[str, list[str]] | None = None
        self._lock = threading.Lock()

    def _sim(self, key: str, message, reply_type, attempts: int = 3):
        """A sim request, tried again after a short pause when nobody answered, it timed out or was busy."""
        for attempt in range(1, attempts + 1):
            try:
                return bus.request(self.session, key, message, reply_type, timeout=self.config.sim_timeout_s)
            except TapaError as exc:
                if exc.code not in (ErrorCode.TIMEOUT, ErrorCode.BUSY, ErrorCode.UNAVAILABLE) or attempt == attempts:
                    if exc.code == ErrorCode.UNAVAILABLE:
                        exc.message = f"the simulator does not answer ({exc.message}): start it with 'tapa-sim serve'"
                    raise
                time.sleep(0.2 * attempt)

    def vocabulary(self, room: str) -> list[str]:
        with self._lock:
            if self._vocabulary is None:
                self._vocabulary = self._sim(keys.SIM_VOCABULARY, VocabularyRequest(), VocabularyReply).rooms
        words = self._vocabulary.get(room, [])
        if not words:
            raise TapaError(ErrorCode.INVALID, f"the simulator has no vocabulary for room type {room}")
        return words

    def explore(
        self, request: ExploreRequest, emit: bus.Emit | None = None, on_view: OnView | None = None
    ) -> ExploreReply:
        params = request.params
        strategies.check_params(request.strategy, params)
        started = time.perf_counter()
        reach = self._sim(keys.sim_reachable(request.scene), ReachableRequest(grid=params.grid), ReachableReply)
        got_reachable = time.perf_counter()
        selection = strategies.select(request.strategy, reach.positions, params)
        poses = strategies.views(selection.points, params)
        if len(poses) > self.config.max_views:
            raise TapaError(
                ErrorCode.INVALID,
                f"{len(poses)} views are more than this explorer's limit of {self.config.max_views}: "
                "use a larger grid, a larger unit angle or another strategy",
            )
        vocab = self.vocabulary(reach.room)
        self.pool.wait_for_replicas()
        selected = time.perf_counter()
        if emit:
            emit(
                Progress(stage="plan", total=len(poses), message=f"{len(selection.points)} points, {len(poses)} views")
            )

        def one(index: int) -> ViewResult:
            point, pose = poses[index]
            t0 = time.perf_counter()
            frame = self._sim(
                keys.sim_frame(request.scene),
                FrameRequest(
                    pose=pose,
                    width=params.width,
                    height=params.height,
                    fov=self.config.fov,
                    include=["rgb", "mask", "depth"] if self.config.depth else ["rgb", "mask"],
                    encoding=self.config.encoding,
                ),
                FrameReply,
            )
            if frame.rgb is None:
                raise TapaError(ErrorCode.INTERNAL, f"the simulator sent no RGB for view {index}")
            t1 = time.perf_counter()
            done = self.pool.detect(
                DetectRequest(
                    frame_id=frame_id(request, index),
                    image=frame.rgb,
                    vocabulary=vocab,
                    mask=frame.mask,
                    instances=frame.instances,
                    room=reach.room,
                    seed=params.seed,
                )
            )
            t2 = time.perf_counter()
            where = locations_of(frame, done.reply.detections, self.config)
            return ViewResult(
                index, point, pose, frame, done.reply, done.replica, done.attempts, t1 - t0, t2 - t1, where
            )

        results: dict[str, ViewResult] = {}
        with ThreadPoolExecutor(max_workers=max(1, self.config.frame_workers), thread_name_prefix="view") as workers:
            futures = [workers.submit(one, i) for i in range(len(poses))]
            try:
                for future in as_completed(futures):
                    view = future.result()
                    fid = view.detect.frame_id
                    if fid != frame_id(request, view.index):
                        raise TapaError(ErrorCode.INTERNAL, f"replica {view.replica} answered for frame {fid}")
                    if fid in results:  # never count a frame twice
                        continue
                    results[fid] = view
                    if on_view:
                        on_view(view)
                    if emit:
                        labels = sorted({d.label for d in view.detect.detections})
                        emit(
                            Progress(
                                stage="view",
                                done=len(results),
                                total=len(poses),
                                message=f"view {view.index + 1}/{len(poses)} on {view.replica}",
                                data={"frame_id": fid, "replica": view.replica, "labels": labels},
                            )
                        )
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        viewed = time.perf_counter()
        ordered = sorted(results.values(), key=lambda v: v.index)
        fused = [fusion.View(v.index, v.point, v.detect.detections, v.locations) for v in ordered]
        objects, union = fusion.fuse(fused, params)
        finished = time.perf_counter()
        return ExploreReply(
            scene=reach.scene,
            room=reach.room,
            strategy=request.strategy,
            params=params,
            poses=[v.pose for v in ordered],
            n_images=len(ordered),
            objects=objects,
            union=union,
            backend=",".join(sorted({v.detect.backend for v in ordered})),
            points=[(float(x), float(z)) for x, z in selection.points],
            reachable=len(reach.positions),
            k=selection.k,
            wcss=selection.wcss,
            views=[
                ViewRecord(
                    index=v.index,
                    frame_id=v.detect.frame_id,
                    pose=v.pose,
                    point=v.point,
                    replica=v.replica,
                    attempts=v.attempts,
                    detections=v.detect.detections,
                )
                for v in ordered
            ],
            timings={
                "reachable_s": got_reachable - started,
                "select_s": selected - got_reachable,
                "views_s": viewed - selected,
                "render_s": sum(v.render_s for v in ordered),
                "detect_s": sum(v.detect_s for v in ordered),
                "fusion_s": finished - viewed,
                "total_s": finished - started,
            },
        )

    def close(self) -> None:
        self.pool.close()
