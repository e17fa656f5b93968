"""The 120 iTHOR floor plans, from the object metadata that the ``procthor`` wheel ships.

``databases/ai2thor-object-metadata.json`` holds AI2-THOR's ``metadata['objects']`` of every
iTHOR scene, laid out as ``tapa_shared.ithor.ROOMS`` says. The file is read with
``importlib.resources`` (procthor's modules are never imported: they pull heavy dependencies).

The JSON (43 MB) is converted once into a compact msgpack cache of the fields the simulator
uses; the cache is rebuilt whenever the source file changes (size, mtime or cache format).
"""

from __future__ import annotations

import functools
import importlib.resources
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

import msgspec

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.ithor import ROOM_TYPES, ROOMS, scene_name

log = logging.getLogger("tapa.sim.metadata")

CACHE_FORMAT = 1
ENV_CACHE_DIR = "TAPA_SIM_CACHE_DIR"

# Types the simulator draws as room geometry rather than as objects (left out of the vocabulary).
STRUCTURAL_TYPES = frozenset({"Floor"})


class SceneObject(msgspec.Struct, array_like=True, frozen=True):
    """One object of a scene: AI2-THOR's fields that the simulator needs, nothing else."""

    object_id: str
    object_type: str
    name: str
    center: tuple[float, float, float]  # axis-aligned box centre (AI2-THOR x, y up, z)
    size: tuple[float, float, float]  # axis-aligned box size
    position: tuple[float, float, float]
    rotation: tuple[float, float, float]
    pickupable: bool
    openable: bool
    toggleable: bool
    sliceable: bool
    receptacle: bool
    moveable: bool
    is_open: bool
    is_toggled: bool
    parents: tuple[str, ...]
    contents: tuple[str, ...]  # receptacleObjectIds

    @property
    def box_min(self) -> tuple[float, float, float]:
        return tuple(c - s / 2 for c, s in zip(self.center, self.size, strict=True))  # type: ignore[return-value]

    @property
    def box_max(self) -> tuple[float, float, float]:
        return tuple(c + s / 2 for c, s in zip(self.center, self.size, strict=True))  # type: ignore[return-value]


class SceneData(msgspec.Struct, array_like=True, frozen=True):
    name: str
    room: str
    objects: tuple[SceneObject, ...]


class _CacheFile(msgspec.Struct, array_like=True):
    source_key: str
    scenes: list[SceneData]


def _xyz(d: dict | None) -> tuple[float, float, float]:
    d = d or {}
    return (float(d.get("x", 0.0)), float(d.get("y", 0.0)), float(d.get("z", 0.0)))


def object_from_ai2thor(obj: dict[str, Any]) -> SceneObject:
    """Convert one AI2-THOR object dict (metadata JSON or a live ``Event``) to a ``SceneObject``."""
    box = obj.get("axisAlignedBoundingBox") or {}
    return SceneObject(
        object_id=obj["objectId"],
        object_type=obj["objectType"],
        name=obj.get("name") or obj["objectId"],
        center=_xyz(box.get("center") or obj.get("position")),
        size=_xyz(box.get("size")),
        position=_xyz(obj.get("position")),
        rotation=_xyz(obj.get("rotation")),
        pickupable=bool(obj.get("pickupable")),
        openable=bool(obj.get("openable")),
        toggleable=bool(obj.get("toggleable")),
        sliceable=bool(obj.get("sliceable")),
        receptacle=bool(obj.get("receptacle")),
        moveable=bool(obj.get("moveable")),
        is_open=bool(obj.get("isOpen")),
        is_toggled=bool(obj.get("isToggled")),
        parents=tuple(obj.get("parentReceptacles") or ()),
        contents=tuple(obj.get("receptacleObjectIds") or ()),
    )


def source_path() -> Path:
    return Path(str(importlib.resources.files("procthor") / "databases" / "ai2thor-object-metadata.json"))


def _source_key(path: Path) -> str:
    st = path.stat()
    return f"{CACHE_FORMAT}:{path}:{st.st_size}:{st.st_mtime_ns}"


def default_cache_dir() -> Path:
    if os.environ.get(ENV_CACHE_DIR):
        return Path(os.environ[ENV_CACHE_DIR])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tapa-sim"


def _read_source(path: Path) -> list[SceneData]:
    raw = msgspec.json.decode(path.read_bytes())
    return [
        SceneData(
            name=scene_name(group, local),
            room=group.room,
            objects=tuple(object_from_ai2thor(o) for o in objects),
        )
        for group in ROOMS
        for local, objects in enumerate(raw[group.metadata_key], start=1)
    ]


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)  # atomic: parallel processes never see half a file
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_scenes(cache_dir: str | os.PathLike | None = None) -> list[SceneData]:
    """All 120 scenes, from the compact cache when it is current, else from the JSON (then cached)."""
    source = source_path()
    key = _source_key(source)
    cache = Path(cache_dir or default_cache_dir()) / "ithor-scenes.msgpack"
    try:
        cached = msgspec.msgpack.decode(cache.read_bytes(), type=_CacheFile)
        if cached.source_key == key:
            return cached.scenes
    except (OSError, msgspec.DecodeError, msgspec.ValidationError):
        pass
    log.info("building the scene cache %s from %s", cache, source)
    scenes = _read_source(source)
    try:
        _write_atomic(cache, msgspec.msgpack.encode(_CacheFile(source_key=key, scenes=scenes)))
    except OSError as exc:  # a read-only home still works, only slower at start
        log.warning("cannot write the scene cache %s: %s", cache, exc)
    return scenes


class Catalog:
    """Scene data by name, loaded once per process."""

    def __init__(self, scenes: list[SceneData]):
        self.scenes = {s.name: s for s in scenes}

    def get(self, name: str) -> SceneData | None:
        return self.scenes.get(name)

    def require(self, name: str) -> SceneData:
        """The scene called ``name``; ``unknown_scene`` for anything else."""
        data = self.scenes.get(name) if isinstance(name, str) else None
        if data is None:
            raise TapaError(
                ErrorCode.UNKNOWN_SCENE,
                f"unknown scene {name!r}: use one of the iTHOR floor plans FloorPlan1-30, 201-230, 301-330, 401-430",
                {"scene": str(name)},
            )
        return data

    def vocabulary(self) -> dict[str, list[str]]:
        """Per room type, the sorted AI2-THOR object types of its 30 scenes (without structural types)."""
        rooms: dict[str, set[str]] = {room: set() for room in ROOM_TYPES}
        for scene in self.scenes.values():
            rooms[scene.room].update(o.object_type for o in scene.objects if o.object_type not in STRUCTURAL_TYPES)
        return {room: sorted(types) for room, types in rooms.items()}


@functools.cache
def catalog(cache_dir: str = "") -> Catalog:
    """The catalog of ``cache_dir`` (empty: the default cache), loaded once per process."""
    return Catalog(load_scenes(cache_dir))
