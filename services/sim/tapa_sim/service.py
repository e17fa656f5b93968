"""``tapa-sim serve``: the simulator on the Zenoh bus.

| key                         | request -> reply                        |
|-----------------------------|-----------------------------------------|
| tapa/sim/scenes             | ScenesRequest -> ScenesReply            |
| tapa/sim/vocabulary         | VocabularyRequest -> VocabularyReply    |
| tapa/sim/<scene>/reachable  | ReachableRequest -> ReachableReply      |
| tapa/sim/<scene>/frame      | FrameRequest -> FrameReply              |
| tapa/sim/<scene>/truth      | TruthRequest -> TruthReply (evaluation) |
| tapa/sim/<scene>/map        | MapRequest -> MapReply (PNG)            |

The scene is taken from the key. Frames: ``encoding`` applies to RGB; depth (float32 metres)
and the mask (int32 object index, -1 none) always travel raw, since PNG/JPEG would lose them.
Large raw payloads go through Zenoh's shared memory when client and service share a host
(Zenoh 1.10 does that by itself for payloads over a few kB).
"""

from __future__ import annotations

import io
import logging

import msgspec
from PIL import Image as PILImage

from tapa_shared import keys
from tapa_shared.bus import Service
from tapa_shared.config import BusConfig
from tapa_shared.images import to_image
from tapa_shared.schemas import (
    FrameReply,
    FrameRequest,
    Image,
    MapReply,
    MapRequest,
    ObjectInfo,
    Pose,
    ReachableReply,
    ReachableRequest,
    SceneInfo,
    ScenesReply,
    ScenesRequest,
    TruthReply,
    TruthRequest,
    VocabularyReply,
    VocabularyRequest,
)

from .backends import Backend, make_backend
from .config import SimConfig
from .drawing import draw_map
from .metadata import SceneObject

log = logging.getLogger("tapa.sim")


def object_info(obj: SceneObject) -> ObjectInfo:
    return ObjectInfo(
        object_id=obj.object_id,
        object_type=obj.object_type,
        position=obj.position,
        size=obj.size,
        pickupable=obj.pickupable,
        openable=obj.openable,
        toggleable=obj.toggleable,
        sliceable=obj.sliceable,
        receptacle=obj.receptacle,
        parents=list(obj.parents),
    )


class SimHandlers:
    """Request handlers over one backend (each takes the request and the concrete key)."""

    def __init__(self, backend: Backend, config: SimConfig):
        self.backend = backend
        self.config = config

    def scenes(self, req: ScenesRequest, key: str) -> ScenesReply:
        return ScenesReply(scenes=[SceneInfo(scene=s, room=r) for s, r in self.backend.scenes()])  # type: ignore[arg-type]

    def vocabulary(self, req: VocabularyRequest, key: str) -> VocabularyReply:
        return VocabularyReply(rooms=self.backend.vocabulary())

    def reachable(self, req: ReachableRequest, key: str) -> ReachableReply:
        scene = keys.chunk(key, 2)
        room = self.backend.room(scene)
        positions, start = self.backend.reachable(scene, req.grid)
        return ReachableReply(
            scene=scene,
            room=room,  # type: ignore[arg-type]
            grid=req.grid,
            positions=positions,
            start=Pose(x=start.x, z=start.z, rotation=start.rotation, horizon=start.horizon),
        )

    def frame(self, req: FrameRequest, key: str) -> FrameReply:
        scene = keys.chunk(key, 2)
        self.backend.room(scene)  # unknown scene first, before judging the pose
        p = req.pose
        frame = self.backend.frame(scene, p.x, p.z, p.rotation, p.horizon, req.width, req.height, req.fov)
        include = set(req.include)
        return FrameReply(
            scene=scene,
            pose=p,
            rgb=to_image(frame.rgb, req.encoding, self.config.jpeg_quality) if "rgb" in include else None,
            depth=to_image(frame.depth, "raw") if "depth" in include else None,
            mask=to_image(frame.ids, "raw") if "mask" in include else None,
            instances=frame.instances if "mask" in include else {},
            visible=frame.visible,
        )

    def truth(self, req: TruthRequest, key: str) -> TruthReply:
        scene = keys.chunk(key, 2)
        room = self.backend.room(scene)
        return TruthReply(scene=scene, room=room, objects=[object_info(o) for o in self.backend.truth(scene)])  # type: ignore[arg-type]

    def map(self, req: MapRequest, key: str) -> MapReply:
        scene = keys.chunk(key, 2)
        room = self.backend.room(scene)
        reachable = self.backend.reachable(scene, req.grid)[0] if req.grid is not None else []
        png = draw_map(
            **self.backend.plan(scene),
            reachable=reachable,
            poses=[msgspec.structs.asdict(p) for p in req.poses],
            size_px=req.size,
        )
        with PILImage.open(io.BytesIO(png)) as pil:
            width, height, channels = pil.width, pil.height, len(pil.getbands())
        return MapReply(
            scene=scene,
            room=room,  # type: ignore[arg-type]
            image=Image(encoding="png", width=width, height=height, channels=channels, data=png),
        )


def build_service(bus: BusConfig, config: SimConfig, instance: str | None = None) -> tuple[Service, Backend]:
    """The service with every queryable declared (not yet announced)."""
    backend = make_backend(config)
    handlers = SimHandlers(backend, config)
    service = Service("sim", bus, instance)
    limit = config.max_request_bytes
    service.queryable(keys.SIM_SCENES, ScenesRequest, handlers.scenes, workers=1, max_bytes=limit)
    service.queryable(keys.SIM_VOCABULARY, VocabularyRequest, handlers.vocabulary, workers=1, max_bytes=limit)
    service.queryable(keys.SIM_REACHABLE_ANY, ReachableRequest, handlers.reachable, workers=1, max_bytes=limit)
    service.queryable(keys.SIM_FRAME_ANY, FrameRequest, handlers.frame, workers=config.workers, max_bytes=limit)
    service.queryable(keys.SIM_TRUTH_ANY, TruthRequest, handlers.truth, workers=1, max_bytes=limit)
    service.queryable(keys.SIM_MAP_ANY, MapRequest, handlers.map, workers=1, max_bytes=limit)
    return service, backend
