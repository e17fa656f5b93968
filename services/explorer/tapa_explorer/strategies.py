"""Standing-point strategies of the TaPA paper, on the reachable points of a scene.

Every strategy returns points that are reachable (the input set) and is deterministic for a
seed. ``views`` then turns points into poses: 360 / D rotations by the unit angle D at each.

* traversal: every reachable grid point;
* random: a seeded sample of N % of the grid points (at least one);
* centre: the reachable point nearest the centroid of the reachable area;
* blockwise: K-means (seeded) over the reachable points for K = 1..max_k, K chosen at the
  elbow of the WCSS curve, each centroid snapped to its nearest reachable point (distinct).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ExploreParams, Pose

Points = np.ndarray  # n × 2 (x, z)


@dataclass
class Selection:
    points: Points  # chosen standing points, each one of the reachable points
    k: int = 0  # block-wise only
    wcss: list[float] = field(default_factory=list)  # block-wise only: WCSS for K = 1..len(wcss)


def check_params(strategy: str, params: ExploreParams) -> None:
    """What the schema bounds cannot say: raise ``invalid`` before any work starts."""
    if params.grid <= 0:
        raise TapaError(ErrorCode.INVALID, f"grid size must be positive, got {params.grid}")
    if not 0 < params.ratio <= 100:
        raise TapaError(ErrorCode.INVALID, f"random ratio N must be in (0, 100] percent, got {params.ratio}")
    if params.rotation <= 0 or 360 % params.rotation:
        raise TapaError(
            ErrorCode.INVALID,
            f"unit rotation D={params.rotation} must divide 360 (30, 45, 60, 90, 120, ...) to close the circle",
        )
    if strategy not in STRATEGIES:
        raise TapaError(ErrorCode.INVALID, f"unknown strategy {strategy!r}: choose one of {', '.join(STRATEGIES)}")


def traversal(points: Points, params: ExploreParams) -> Selection:
    return Selection(points=points.copy())


def random_points(points: Points, params: ExploreParams) -> Selection:
    count = max(1, round(len(points) * params.ratio / 100.0))
    rng = np.random.default_rng(params.seed)
    chosen = np.sort(rng.choice(len(points), size=min(count, len(points)), replace=False))
    return Selection(points=points[chosen])


def _nearest(points: Points, target: np.ndarray) -> int:
    return int(np.argmin(((points - target) ** 2).sum(axis=1)))


def centre(points: Points, params: ExploreParams) -> Selection:
    return Selection(points=points[[_nearest(points, points.mean(axis=0))]])


def elbow(wcss: list[float]) -> int:
    """K at the elbow of a decreasing WCSS curve (K = 1..len): the point farthest below the chord.

    Both axes are normalised to [0, 1] first (the "kneedle" construction), so the choice does
    not depend on the units of the scene.
    """
    n = len(wcss)
    if n <= 2:
        return n if n == 2 and wcss[1] < 0.5 * wcss[0] else 1
    y = np.asarray(wcss, dtype=float)
    span = y[0] - y[-1]
    if span <= 0:
        return 1
    x = np.linspace(0.0, 1.0, n)
    y = (y - y[-1]) / span  # 1 at K=1, 0 at K=max
    distance = (1.0 - x) - y  # chord from (0, 1) to (1, 0) minus the curve
    return int(np.argmax(distance)) + 1


def blockwise(points: Points, params: ExploreParams) -> Selection:
    from sklearn.cluster import KMeans

    distinct = len(np.unique(points, axis=0))
    k_max = max(1, min(params.max_k, distinct))
    wcss, centres = [], []
    for k in range(1, k_max + 1):
        km = KMeans(n_clusters=k, n_init=4, random_state=params.seed).fit(points)
        wcss.append(float(km.inertia_))
        centres.append(km.cluster_centers_)
    k = elbow(wcss)
    snapped = sorted({_nearest(points, c) for c in centres[k - 1]})  # two centroids may snap to one point
    return Selection(points=points[snapped], k=k, wcss=wcss)


STRATEGIES = {"traversal": traversal, "random": random_points, "centre": centre, "blockwise": blockwise}


def select(strategy: str, positions: list[tuple[float, float]], params: ExploreParams) -> Selection:
    check_params(strategy, params)
    if not positions:
        raise TapaError(ErrorCode.UNREACHABLE, "the scene has no reachable point at this grid size: nothing to explore")
    return STRATEGIES[strategy](np.asarray(positions, dtype=float).reshape(-1, 2), params)


def views(points: Points, params: ExploreParams) -> list[tuple[int, Pose]]:
    """(point index, pose) for every view: 360 / D rotations at each point, at the configured horizon."""
    turns = 360 // params.rotation
    return [
        (i, Pose(x=float(x), z=float(z), rotation=float(t * params.rotation), horizon=params.horizon))
        for i, (x, z) in enumerate(points)
        for t in range(turns)
    ]
