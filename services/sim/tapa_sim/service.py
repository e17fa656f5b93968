"""``tapa-sim serve``: the simulator's six endpoints (``tapa_shared.keys.SIM_*``) over one backend.

The key space and the message types are declared in ``tapa_shared/keys.py``; the scene is a part
of the key (``scene=`` for the handlers). Frames: ``encoding`` applies to RGB; depth (float32
metres) and the mask (int32 object index, -1 none) always travel raw, since PNG/JPEG would lose
them. Large raw payloads go through Zenoh's shared memory when client and service share a host
(Zenoh 1.10 does that by itself for payloads over a few kB).
"""

from __future__ import annotations

import io
import logging
from collections.abc import Callable

import msgspec
from PIL import Image as PILImage

from tapa_shared import keys
from tapa_shared.bus import Service
from tapa_shared.images import to_image
from tapa_shared.schemas import (
    FrameReply,
    FrameRequest,
    Image,
    MapReply,
    MapRequest,
    ObjectInfo,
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
from .frames import View
from .metadata import SceneObject

log = logging.getLogger("tapa.sim")


def object_info(obj: SceneObject) -> ObjectInfo:
    # ObjectInfo's fields are the scene object's of the same names (parents as a list).
    shared = {name: getattr(obj, name) for name in ObjectInfo.__struct_fields__ if name != "parents"}
    return ObjectInfo(**shared, parents=list(obj.parents))


class SimHandlers:
    """The endpoints' handlers over one backend: each takes the request and the key's ``scene``."""

    def __init__(self, backend: Backend, config: SimConfig):
        self.backend = backend
        self.config = config

    def _room(self, scene: str) -> str:
        return self.backend.catalog.require(scene).room

    def scenes(self, request: ScenesRequest) -> ScenesReply:
        scenes = self.backend.catalog.scenes.items()
        return ScenesReply(scenes=[SceneInfo(scene=s, room=d.room) for s, d in scenes])  # type: ignore[arg-type]

    def vocabulary(self, request: VocabularyRequest) -> VocabularyReply:
        return VocabularyReply(rooms=self.backend.catalog.vocabulary())

    def reachable(self, request: ReachableRequest, scene: str) -> ReachableReply:
        room = self._room(scene)
        positions, start = self.backend.reachable(scene, request.grid)
        return ReachableReply(
            scene=scene,
            room=room,  # type: ignore[arg-type]
            grid=request.grid,
            positions=positions,
            start=start,
        )

    def frame(self, request: FrameRequest, scene: str) -> FrameReply:
        frame = self.backend.frame(scene, request.pose, View(request.width, request.height, request.fov))
        include = set(request.include)
        return FrameReply(
            scene=scene,
            pose=request.pose,
            camera=frame.camera,
            rgb=to_image(frame.rgb, request.encoding, self.config.jpeg_quality) if "rgb" in include else None,
            depth=to_image(frame.depth, "raw") if "depth" in include else None,
            mask=to_image(frame.ids, "raw") if "mask" in include else None,
            instances=frame.instances if "mask" in include else {},
            visible=frame.visible,
        )

    def truth(self, request: TruthRequest, scene: str) -> TruthReply:
        objects = [object_info(o) for o in self.backend.truth(scene)]
        return TruthReply(scene=scene, room=self._room(scene), objects=objects)  # type: ignore[arg-type]

    def map(self, request: MapRequest, scene: str) -> MapReply:
        room = self._room(scene)
        reachable = self.backend.reachable(scene, request.grid)[0] if request.grid is not None else []
        png = draw_map(
            **self.backend.plan(scene),
            reachable=reachable,
            poses=[msgspec.structs.asdict(p) for p in request.poses],
            size_px=request.size,
        )
        with PILImage.open(io.BytesIO(png)) as pil:
            width, height, channels = pil.width, pil.height, len(pil.getbands())
        return MapReply(
            scene=scene,
            room=room,  # type: ignore[arg-type]
            image=Image(encoding="png", width=width, height=height, channels=channels, data=png),
        )


def build(service: Service, config: SimConfig) -> Callable[[], None]:
    """Make the backend and serve every SIM_* endpoint on ``service``; returns what closes the backend."""
    backend = make_backend(config)
    log.info("sim: backend %s, %d scenes, LRU of %d", backend.name, len(backend.catalog.scenes), config.lru_size)
    handlers = SimHandlers(backend, config)
    service.serve(keys.SIM_SCENES, handlers.scenes)
    service.serve(keys.SIM_VOCABULARY, handlers.vocabulary)
    service.serve(keys.SIM_REACHABLE, handlers.reachable)
    service.serve(keys.SIM_FRAME, handlers.frame, workers=config.workers)
    service.serve(keys.SIM_TRUTH, handlers.truth)
    service.serve(keys.SIM_MAP, handlers.map)
    return backend.close
