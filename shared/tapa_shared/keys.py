"""The Zenoh key space of TaPA, in one place.

| key expression                   | kind       | request -> reply                                   |
|----------------------------------|------------|----------------------------------------------------|
| tapa/sim/scenes                  | queryable  | ScenesRequest -> ScenesReply                       |
| tapa/sim/vocabulary              | queryable  | VocabularyRequest -> VocabularyReply               |
| tapa/sim/<scene>/reachable       | queryable  | ReachableRequest -> ReachableReply                 |
| tapa/sim/<scene>/frame           | queryable  | FrameRequest -> FrameReply                         |
| tapa/sim/<scene>/truth           | queryable  | TruthRequest -> TruthReply (evaluation only)       |
| tapa/sim/<scene>/map             | queryable  | MapRequest -> MapReply (top-down plan as PNG)      |
| tapa/explorer/explore            | queryable  | ExploreRequest -> Progress* then ExploreReply      |
| tapa/detector/<replica>/detect   | queryable  | DetectRequest -> DetectReply                       |
| tapa/planner/plan                | queryable  | PlanRequest -> Progress* then PlanReply            |
| tapa/plan                        | queryable  | GatewayPlanRequest -> Progress* then GatewayPlanReply |
| tapa/explore                     | queryable  | ExploreRequest -> Progress* then ExploreReply (gateway, stored) |
| tapa/scenes/<scene>/objects      | queryable  | SceneObjectsRequest -> SceneObjectsReply (gateway) |
| tapa/alive/<service>/<id>        | liveliness | token held by every running process                |

Scenes sit in the key (not only in the payload) so that access control and
monitoring tools can see which scene a request concerns.
"""

from __future__ import annotations

import re

ROOT = "tapa"

SIM_SCENES = "tapa/sim/scenes"
SIM_VOCABULARY = "tapa/sim/vocabulary"
SIM_REACHABLE_ANY = "tapa/sim/*/reachable"
SIM_FRAME_ANY = "tapa/sim/*/frame"
SIM_TRUTH_ANY = "tapa/sim/*/truth"
SIM_MAP_ANY = "tapa/sim/*/map"

EXPLORER_EXPLORE = "tapa/explorer/explore"

DETECTOR_DETECT_ANY = "tapa/detector/*/detect"

PLANNER_PLAN = "tapa/planner/plan"

GATEWAY_PLAN = "tapa/plan"
GATEWAY_EXPLORE = "tapa/explore"
SCENE_OBJECTS_ANY = "tapa/scenes/*/objects"

ALIVE_ANY = "tapa/alive/**"

# A chunk of a key expression may not contain these (Zenoh reserves them).
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_chunk(value: str, what: str) -> str:
    """Return ``value`` if it is usable as one chunk of a key, else raise ValueError."""
    if not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} cannot be used in a key: use letters, digits, '_', '-', '.'")
    return value


def sim_reachable(scene: str) -> str:
    return f"tapa/sim/{check_chunk(scene, 'scene')}/reachable"


def sim_frame(scene: str) -> str:
    return f"tapa/sim/{check_chunk(scene, 'scene')}/frame"


def sim_truth(scene: str) -> str:
    return f"tapa/sim/{check_chunk(scene, 'scene')}/truth"


def sim_map(scene: str) -> str:
    return f"tapa/sim/{check_chunk(scene, 'scene')}/map"


def detector_detect(replica: str) -> str:
    return f"tapa/detector/{check_chunk(replica, 'replica')}/detect"


def scene_objects(scene: str) -> str:
    return f"tapa/scenes/{check_chunk(scene, 'scene')}/objects"


def alive(service: str, instance: str) -> str:
    return f"tapa/alive/{check_chunk(service, 'service')}/{check_chunk(instance, 'instance')}"


def alive_prefix(service: str) -> str:
    return f"tapa/alive/{check_chunk(service, 'service')}/*"


def chunk(key: str, index: int) -> str:
    """The ``index``-th chunk of a concrete key (``chunk('tapa/sim/X/frame', 2) == 'X'``)."""
    return str(key).split("/")[index]
