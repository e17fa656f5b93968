"""Standing-point strategies of the TaPA paper, on the reachable points of a scene.

Every strategy returns points that are reachable (the input set) and is deterministic for a
seed. ``views`` then turns points into poses: 360 / D rotations by the unit angle D at each,
or the headings the strategy chose for each point (coverage).

* traversal: every reachable grid point;
* random: a seeded sample of N % of the grid points (at least one);
* centre: the reachable point nearest the centroid of the reachable area;
* blockwise: K-means (seeded) over the reachable points for K = 1..max_k, K chosen at the
  elbow of the WCSS curve, each centroid snapped to its nearest reachable point (distinct);
* coverage (not in the paper): views planned to see the room's surfaces with few images, from
  the reachable grid alone. The grid cells within ``SURFACE_DEPTH`` of reachable ones that are
  not reachable themselves (furniture, counters, walls, objects on the floor) are the
  *surface*; a candidate view is a reachable point with a heading (a multiple of D) and sees
  the surface cells within its horizontal field of view and ``COVER_RANGE`` metres whose line
  of sight crosses only free cells. Greedy set cover picks the view that sees the most cells
  not seen yet, until the best adds under ``COVER_STOP`` of the surface any view can see.
  Only the chosen headings are taken.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ExploreParams, Pose

from .config import ExplorerConfig

Points = np.ndarray  # n × 2 (x, z)

# Coverage: what a view is assumed to see. The sim renders at the explorer's vertical field of
# view. Range, depth and stop were tuned on validation scenes (FloorPlan21, 23, 221, 321, 421 at
# G=0.25 D=60): counting cells up to 2-3 m as seen picks fewer views that then miss the small
# objects on them (pens, shakers, keys), so a cell counts only when a view is close to it.
VERTICAL_FOV = ExplorerConfig.fov
COVER_RANGE = 1.5  # metres from the standing point to a surface cell's centre
SURFACE_DEPTH = 0.5  # metres of furniture beyond the free floor's edge that a view can see over
COVER_STOP = 0.03  # stop when the best next view adds less than this share of the seeable surface
SAMPLES_AT_ONCE = 1 << 21  # sight-line samples computed in one block (about 100 MB of arrays)


@dataclass
class Selection:
    points: Points  # chosen standing points, each one of the reachable points
    k: int = 0  # block-wise only
    wcss: list[float] = field(default_factory=list)  # block-wise only: WCSS for K = 1..len(wcss)
    headings: list[list[float]] | None = None  # rotations per point (coverage); None: every turn by D
    surface: Points | None = None  # coverage only: centres (x, z) of every surface cell
    covered: Points | None = None  # coverage only: centres of the surface cells the chosen views see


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


def horizontal_fov(params: ExploreParams) -> float:
    """Degrees across the image's width: the vertical field of view widened by the aspect ratio."""
    half = math.radians(VERTICAL_FOV) / 2
    return math.degrees(2 * math.atan(math.tan(half) * params.width / params.height))


@dataclass
class Surface:
    """The reachable points on their lattice, and the cells next to them that the agent cannot enter."""

    origin: np.ndarray  # (x, z) of lattice cell (0, 0)
    grid: float
    free: np.ndarray  # bool per lattice cell: reachable
    cells: np.ndarray  # m × 2 lattice indices of the surface cells

    def centres(self, cells: np.ndarray) -> Points:
        return self.origin + cells * self.grid


def _depth_cells(grid: float) -> int:
    return max(1, round(SURFACE_DEPTH / grid))


def surface_of(points: Points, grid: float) -> Surface:
    """Cells within ``SURFACE_DEPTH`` of a reachable one that are not reachable themselves.

    The lattice is that much wider than the reachable area on every side, so walls by the free
    floor count; a counter's or a table's top is deeper than its edge, hence the depth.
    """
    reach = _depth_cells(grid)
    origin = points.min(axis=0) - reach * grid
    index = np.rint((points - origin) / grid).astype(int)
    free = np.zeros(tuple(index.max(axis=0) + reach + 1), dtype=bool)
    free[index[:, 0], index[:, 1]] = True
    padded = np.pad(free, reach)
    near = np.zeros_like(free)
    for dx in range(2 * reach + 1):  # square neighbourhood: a diagonal neighbour is as near a view
        for dz in range(2 * reach + 1):
            near |= padded[dx : dx + free.shape[0], dz : dz + free.shape[1]]
    return Surface(origin=origin, grid=grid, free=free, cells=np.argwhere(near & ~free))


def sightlines(surface: Surface, points: Points) -> np.ndarray:
    """n × m bool: surface cell j is within ``COVER_RANGE`` of point i and nothing blocks the way.

    The segment is sampled at most a quarter of a cell apart and must cross free cells only, but
    within ``SURFACE_DEPTH`` of the target's cell: the camera looks down over the near edge of
    what it looks at. A quarter of a cell is short enough to hit any cell the segment crosses
    deeper than a tenth of a cell from its sides (a chord past such a corner is over 0.28 cells).
    """
    steps = int(math.ceil(4 * COVER_RANGE / surface.grid)) + 1
    per_block = max(1, SAMPLES_AT_ONCE // max(1, len(surface.cells) * steps))  # bounded memory on fine grids
    blocks = [points[i : i + per_block] for i in range(0, len(points), per_block)]
    return np.concatenate([_sightlines(surface, block, steps) for block in blocks])


def _sightlines(surface: Surface, points: Points, steps: int) -> np.ndarray:
    targets = surface.centres(surface.cells)
    delta = targets[None, :, :] - points[:, None, :]  # n × m × 2
    length = np.linalg.norm(delta, axis=-1)
    t = np.linspace(0.0, 1.0, steps)
    samples = points[:, None, None, :] + delta[:, :, None, :] * t[None, None, :, None]  # n × m × s × 2
    index = np.rint((samples - surface.origin) / surface.grid).astype(int)
    inside = np.all((index >= 0) & (index < surface.free.shape), axis=-1)
    clipped = np.clip(index, 0, np.array(surface.free.shape) - 1)
    free = inside & surface.free[clipped[..., 0], clipped[..., 1]]
    near = np.abs(index - surface.cells[None, :, None, :]).max(axis=-1) <= _depth_cells(surface.grid)
    return np.all(free | near, axis=-1) & (length <= COVER_RANGE)


def view_cover(surface: Surface, points: Points, params: ExploreParams) -> np.ndarray:
    """(n · 360/D) × m bool: what each candidate view (point i, turn t at row i · turns + t) sees."""
    turns = 360 // params.rotation
    targets = surface.centres(surface.cells)
    delta = targets[None, :, :] - points[:, None, :]
    bearing = np.degrees(np.arctan2(delta[..., 0], delta[..., 1]))  # rotation 0 looks along +z, 90 along +x
    headings = np.arange(turns) * params.rotation
    off = (bearing[:, None, :] - headings[None, :, None] + 180.0) % 360.0 - 180.0  # n × turns × m
    within = np.abs(off) <= horizontal_fov(params) / 2
    return (within & sightlines(surface, points)[:, None, :]).reshape(len(points) * turns, -1)


def greedy_cover(cover: np.ndarray, stop: float) -> list[int]:
    """Rows chosen one at a time, each the one adding the most columns not covered yet (lowest row on ties).

    After the first, stops when the best row adds fewer than ``stop`` × (columns any row covers),
    or nothing: a large room whose best view sees little of it still gets that view.
    """
    reachable = cover.any(axis=0)
    least = max(1.0, stop * reachable.sum())
    left = reachable.copy()
    chosen: list[int] = []
    while left.any():
        gains = cover[:, left].sum(axis=1)
        best = int(np.argmax(gains))
        if chosen and gains[best] < least:
            break
        chosen.append(best)
        left &= ~cover[best]
    return chosen


def coverage(points: Points, params: ExploreParams) -> Selection:
    surface = surface_of(points, params.grid)
    cover = view_cover(surface, points, params)
    chosen = greedy_cover(cover, COVER_STOP)
    if not chosen:  # a grid coarser than COVER_RANGE: no surface cell is near any point; look around the centre
        return centre(points, params)
    turns = 360 // params.rotation
    at: dict[int, list[float]] = {}
    for row in sorted(chosen):
        at.setdefault(row // turns, []).append(float((row % turns) * params.rotation))
    seen = cover[chosen].any(axis=0)
    return Selection(
        points=points[list(at)],
        headings=list(at.values()),
        surface=surface.centres(surface.cells),
        covered=surface.centres(surface.cells[seen]),
    )


STRATEGIES = {
    "traversal": traversal,
    "random": random_points,
    "centre": centre,
    "blockwise": blockwise,
    "coverage": coverage,
}


def select(strategy: str, positions: list[tuple[float, float]], params: ExploreParams) -> Selection:
    check_params(strategy, params)
    if not positions:
        raise TapaError(ErrorCode.UNREACHABLE, "the scene has no reachable point at this grid size: nothing to explore")
    return STRATEGIES[strategy](np.asarray(positions, dtype=float).reshape(-1, 2), params)


def views(points: Points, params: ExploreParams, headings: list[list[float]] | None = None) -> list[tuple[int, Pose]]:
    """(point index, pose) for every view at the configured horizon: at each point the rotations
    ``headings`` gives for it, or (None) the 360 / D turns by the unit angle."""
    every = [float(t * params.rotation) for t in range(360 // params.rotation)]
    return [
        (i, Pose(x=float(x), z=float(z), rotation=rotation, horizon=params.horizon))
        for i, (x, z) in enumerate(points)
        for rotation in (every if headings is None else headings[i])
    ]
