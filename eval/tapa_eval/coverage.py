"""References for view planning, from the simulator's ground truth (evaluation only).

A strategy's candidate views are its reachable points × headings (multiples of the unit angle
D) at one camera horizon. Rendering every candidate and listing the object types each shows
gives two references for any strategy that picks among them:

* **ceiling**: the recall of the union of all candidates over the scene's object types. Objects
  inside closed receptacles, and those the renderer hides inside others, are seen by no view, so
  no strategy does better;
* **floor**: how many candidates a greedy set cover needs to see every type any candidate sees
  (lowest candidate on ties). Greedy set cover is within a factor ln(types) of the optimum and is
  what "as few images as possible" can be measured against.

A type is seen in a view by the exact detector's rule: one of its instances covers at least
``min_area`` of the image in the instance mask (``tapa_detector``'s default, 0.0005), under the
type its objectId begins with (a SinkBasin's id begins with its Sink's: the detector can only
ever say Sink). The scene's types are those of the ground truth less the structural ``Floor``,
which no vocabulary lists.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import zenoh

from tapa_shared import bus, keys
from tapa_shared.images import from_image
from tapa_shared.schemas import FrameReply, FrameRequest, Pose, ReachableReply, ReachableRequest, TruthReply

MIN_AREA = 0.0005  # the exact detector's default share of the image an instance must cover
STRUCTURAL = frozenset({"Floor"})


def scene_types(truth: TruthReply) -> set[str]:
    return {o.object_type for o in truth.objects} - STRUCTURAL


def frame_types(frame: FrameReply, min_area: float = MIN_AREA) -> frozenset[str]:
    """Types with an instance covering ``min_area`` of ``frame`` (which needs its mask)."""
    if frame.mask is None:
        raise ValueError("frame_types needs the frame's instance mask (include 'mask')")
    ids = from_image(frame.mask).ravel()
    counts = np.bincount(ids[ids >= 0])
    least = min_area * ids.size
    shown = {
        object_id.split("|", 1)[0] for i, object_id in frame.instances.items() if i < counts.size and counts[i] >= least
    }
    return frozenset(shown - STRUCTURAL)


def candidates(positions: Sequence[tuple[float, float]], rotation: int, horizon: float) -> list[Pose]:
    """Every reachable point × every heading by ``rotation`` degrees, point by point."""
    return [
        Pose(x=float(x), z=float(z), rotation=float(t * rotation), horizon=horizon)
        for x, z in positions
        for t in range(360 // rotation)
    ]


def greedy_floor(views: Sequence[frozenset[str]]) -> list[int]:
    """Indices of the views a greedy set cover takes to see every type any view sees."""
    left = set().union(*views)
    chosen: list[int] = []
    while left:
        best = max(range(len(views)), key=lambda i: (len(views[i] & left), -i))
        chosen.append(best)
        left -= views[best]
    return chosen


@dataclass
class References:
    types: set[str]  # the scene's object types (truth less Floor)
    seen: set[str]  # what the union of the candidates sees
    candidates: int
    floor_views: list[int]  # greedy set cover of ``seen``, in the order taken

    @property
    def ceiling(self) -> float:
        return len(self.seen & self.types) / len(self.types) if self.types else 1.0

    @property
    def floor(self) -> int:
        return len(self.floor_views)

    def recall(self, listed: Sequence[str]) -> float:
        """A list's recall over the scene's types, on the ceiling's scale."""
        return len(set(listed) & self.types) / len(self.types) if self.types else 1.0

    def as_dict(self) -> dict:
        return {
            "types": len(self.types),
            "seen": len(self.seen),
            "candidates": self.candidates,
            "ceiling": self.ceiling,
            "floor": self.floor,
        }


def references(views: Sequence[frozenset[str]], types: set[str]) -> References:
    return References(types=types, seen=set().union(*views), candidates=len(views), floor_views=greedy_floor(views))


Render = Callable[[Pose], FrameReply]


def bus_renderer(session: zenoh.Session, scene: str, width: int, height: int, fov: float) -> Render:
    """Mask-only frames of ``scene`` from ``tapa/sim/<scene>/frame``."""
    key = keys.SIM_FRAME.key(scene=scene)

    def render(pose: Pose) -> FrameReply:
        request = FrameRequest(pose=pose, width=width, height=height, fov=fov, include=["mask"])
        return bus.request(session, key, request, FrameReply, timeout=120)

    return render


def candidate_types(
    session: zenoh.Session,
    scene: str,
    grid: float,
    rotation: int,
    horizon: float,
    width: int = 320,
    height: int = 240,
    fov: float = 90.0,
    min_area: float = MIN_AREA,
    workers: int = 2,
) -> list[frozenset[str]]:
    """Render every candidate view of ``scene`` on the sim and list the types each shows.

    The order is ``candidates(reachable points at grid, rotation, horizon)``.
    """
    reach = bus.request(session, keys.SIM_REACHABLE.key(scene=scene), ReachableRequest(grid=grid), ReachableReply)
    render = bus_renderer(session, scene, width, height, fov)
    poses = candidates(reach.positions, rotation, horizon)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda pose: frame_types(render(pose), min_area), poses))
