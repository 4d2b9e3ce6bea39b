"""Safe paths through seen space: segment-vs-occupancy clearance and re-routing around what was seen.

Pure geometry over a :class:`~flie_bt.perception.seen_space.SeenSpaceMap`, for the safety layer
(flie_bt.safety): it decides; the layer flies.

* **Clearance** of a polyline is the distance from it to the nearest occupied voxel's cube (exact:
  the point-to-box distance is convex along a segment, minimised per voxel).
* **A reference is flown straight** when the straight path keeps ``clearance`` from every occupied
  voxel. Unknown space is allowed on a straight path: the planner's next view pose is beside the
  camera, where it has not looked; only what was seen can block.
* **Never closer than now**: a vehicle already nearer than ``clearance`` (pushed by a gust, or stopped
  by the guard at ``stop_distance``) may fly to any goal no nearer than it is, along a path that dips at
  most ``TANGENT_SLACK`` below that (a leg along a rotated wall meets its voxels' staircase); else it
  could never leave. The goal gets no slack: references could otherwise creep nearer step by step.
* **A blocked path is re-routed**, first through space known to be free (seen through by the camera,
  or flown: the safety layer marks the vehicle's body free) at ``clearance`` from everything occupied:
  a shortest 6-connected path on the voxel grid of a box around start and goal (``margin`` beyond
  them), string-pulled to the fewest straight legs that stay on free cells. Only the last
  ``goal_radius`` before the goal may be unknown (as the straight step into it would be).
* **Else over the top** of what has been seen: up at the start, across at ``climb`` above the highest
  occupied voxel near the straight path (and above both ends), down onto the goal, each leg checked.
* **Else no route**: :class:`NoRouteError` with the reason (the behaviour fails with it).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from flie_bt.perception.seen_space import FREE, UNKNOWN, SeenSpaceMap

__all__ = ["NoRouteError", "Route", "RouteParams", "clearance_of", "plan_route", "required_clearance"]

_PIECE = 2.0  # m: long segments are queried in pieces (a diagonal's bounding box is mostly empty)
TANGENT_SLACK = 0.05  # m: how far a path from a start nearer than the clearance may dip below the start
_GOLDEN_STEPS = 20  # 0.618^20 < 1e-4


class NoRouteError(RuntimeError):
    """No path keeps the clearance: the message says where the obstacle is. ``obstacle`` is set only when
    the goal itself is within ``clearance`` of that seen voxel (no route can help: the caller may move it)."""

    def __init__(self, message: str, obstacle: np.ndarray | None = None, clearance: float = 0.0):
        super().__init__(message)
        self.obstacle = obstacle
        self.clearance = clearance


@dataclass(frozen=True)
class RouteParams:
    """How references are checked and re-routed."""

    clearance: float = 0.5  # m from every occupied voxel
    margin: float = 1.5  # m: the free-space search box reaches this far beyond start and goal
    goal_radius: float = 1.0  # m: the part of a re-route before the goal that may be unknown
    climb: float = 0.5  # m above the highest seen voxel when going over the top
    min_altitude: float = 0.5  # m: re-routes stay this high (the ground is not in the map)
    max_cells: int = 1_500_000  # the search grid is coarsened past this many cells


@dataclass(frozen=True)
class Route:
    """Waypoints from the start (excluded) to the goal (included); ``kind``: direct, free or over."""

    waypoints: tuple[np.ndarray, ...]
    kind: str
    clearance: float  # m, the route's smallest clearance (capped at the query reach)
    blocker: np.ndarray | None = None  # the seen voxel that blocked the straight path (re-routes only)


def clearance_of(
    seen: SeenSpaceMap, path: Sequence[np.ndarray], reach: float
) -> tuple[float, np.ndarray | None]:
    """(distance, nearest occupied voxel centre) of the polyline ``path``; distances are capped at
    ``reach`` (beyond it the voxel is None)."""
    best, where = reach, None
    half = 0.5 * math.sqrt(3.0) * seen.res  # the query box reaches every voxel that could be this near
    pts = [np.asarray(p, dtype=float).reshape(3) for p in path]
    if len(pts) == 1:
        pts = pts * 2
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / _PIECE))
        for i in range(n):
            p, q = a + (b - a) * (i / n), a + (b - a) * ((i + 1) / n)
            lo, hi = np.minimum(p, q) - reach - half, np.maximum(p, q) + reach + half
            centres = seen.occupied_in(lo, hi)
            if not len(centres):
                continue
            d, k = _nearest_cube(centres, 0.5 * seen.res, p, q)
            if d < best:
                best, where = d, centres[k]
    return best, where


def _nearest_cube(centres: np.ndarray, half: float, a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """(distance, index) of the cube (centre, half edge ``half``) nearest the segment a-b, exactly.

    The cube's distance from the segment point nearest its centre is an upper bound; the larger of the
    centre distance less half the diagonal and the per-axis separation of the two is a lower bound. Only
    the cubes whose lower bound beats the best upper bound are minimised along the segment (the distance
    to a box is convex in the point: a golden-section search, to 1e-4 of the segment)."""
    ab = b - a
    denom = float(ab @ ab)
    t0 = np.zeros(len(centres)) if denom < 1e-12 else np.clip((centres - a) @ ab / denom, 0.0, 1.0)

    def box_distance(t: np.ndarray, c: np.ndarray) -> np.ndarray:
        gap = np.abs(a + t[:, None] * ab - c) - half
        return np.sqrt(np.sum(np.maximum(gap, 0.0) ** 2, axis=1))

    upper = box_distance(t0, centres)
    k = int(np.argmin(upper))
    best = float(upper[k])
    if denom < 1e-12:
        return best, k
    seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
    separation = np.maximum(np.maximum(centres - half - seg_hi, seg_lo - centres - half), 0.0).max(axis=1)
    centre = np.sqrt(np.sum((a + t0[:, None] * ab - centres) ** 2, axis=1))
    lower = np.maximum(centre - half * math.sqrt(3.0), separation)
    open_ = np.flatnonzero(lower < best - 1e-9)
    if not len(open_):
        return best, k
    c = centres[open_]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    lo, hi = np.zeros(len(c)), np.ones(len(c))
    m1, m2 = hi - ratio, lo + ratio
    f1, f2 = box_distance(m1, c), box_distance(m2, c)
    for _ in range(_GOLDEN_STEPS):
        left = f1 <= f2  # the minimum is in [lo, m2]
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
        m_new = np.where(left, hi - ratio * (hi - lo), lo + ratio * (hi - lo))
        f_new = box_distance(m_new, c)
        m1, m2, f1, f2 = (
            np.where(left, m_new, m2),
            np.where(left, m1, m_new),
            np.where(left, f_new, f2),
            np.where(left, f1, f_new),
        )
    found = np.minimum(f1, f2)
    j = int(np.argmin(found))
    if found[j] < best:
        return float(found[j]), int(open_[j])
    return best, k


def required_clearance(seen: SeenSpaceMap, start: np.ndarray, clearance: float) -> float:
    """The clearance a path from ``start`` must keep: ``clearance``, or ``TANGENT_SLACK`` less than the
    start already has when it is nearer (never closer than now)."""
    return _needs(seen, start, clearance)[0]


def _needs(seen: SeenSpaceMap, start: np.ndarray, clearance: float) -> tuple[float, float]:
    """(what a path from ``start`` must keep, what its goal must keep): ``clearance``, or when the start
    is nearer, ``TANGENT_SLACK`` less than it for the path and no less for the goal."""
    here, _ = clearance_of(seen, [start], clearance + TANGENT_SLACK)
    return min(clearance, here - TANGENT_SLACK), min(clearance, here)


def plan_route(
    seen: SeenSpaceMap,
    start: np.ndarray,
    goal: np.ndarray,
    params: RouteParams = RouteParams(),
    fence: tuple[np.ndarray, np.ndarray] | None = None,
) -> Route:
    """The path to fly from ``start`` to ``goal``: straight, through known-free space, or over the top.

    ``fence``: the geofence box (lower, upper corners); no waypoint leaves it. Raises :class:`NoRouteError`.
    """
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    need, goal_need = _needs(seen, start, params.clearance)
    at_goal, near = clearance_of(seen, [goal], params.clearance)
    if at_goal < goal_need:
        raise NoRouteError(
            f"the reference {_fmt(goal)} is {at_goal:.2f} m from a seen obstacle at {_fmt(near)} "
            f"(clearance {params.clearance:.2f} m)",
            obstacle=np.asarray(near, dtype=float),
            clearance=goal_need,
        )
    direct, blocker = clearance_of(seen, [start, goal], params.clearance)
    if direct >= need:
        return Route((goal,), "direct", direct)
    for search in (_through_free, _over_the_top):
        route = search(seen, start, goal, need, params, fence)
        if route is not None:
            return Route(route.waypoints, route.kind, route.clearance, blocker)
    raise NoRouteError(
        f"the path to {_fmt(goal)} passes {direct:.2f} m from a seen obstacle at {_fmt(blocker)} and no "
        f"route keeps {need:.2f} m (neither through seen free space nor over the top)"
    )


def _over_the_top(
    seen: SeenSpaceMap,
    start: np.ndarray,
    goal: np.ndarray,
    need: float,
    params: RouteParams,
    fence: tuple[np.ndarray, np.ndarray] | None,
) -> Route | None:
    band = params.clearance + seen.res
    lo = np.minimum(start, goal) - band
    hi = np.maximum(start, goal) + band
    lo[2], hi[2] = -1e3, 1e3
    centres = seen.occupied_in(lo, hi)
    a, b = start[:2], goal[:2]
    ab = b - a
    denom = float(ab @ ab)
    if len(centres):
        t = np.zeros(len(centres)) if denom < 1e-12 else np.clip((centres[:, :2] - a) @ ab / denom, 0, 1)
        near = np.linalg.norm(centres[:, :2] - (a + t[:, None] * ab), axis=1) <= band
        centres = centres[near]
    top = float(centres[:, 2].max()) + 0.5 * seen.res if len(centres) else -math.inf
    z = max(top + params.climb + params.clearance, start[2], goal[2])
    legs = [np.array([start[0], start[1], z]), np.array([goal[0], goal[1], z]), goal]
    path = [start] + [p for i, p in enumerate(legs) if np.linalg.norm(p - ([start, *legs])[i]) > 1e-6]
    if fence is not None and not np.all(_within(np.array(path), fence)):
        return None
    clear, _ = clearance_of(seen, path, params.clearance)
    if clear < need:
        return None
    return Route(tuple(path[1:]), "over", clear)


def _through_free(
    seen: SeenSpaceMap,
    start: np.ndarray,
    goal: np.ndarray,
    need: float,
    params: RouteParams,
    fence: tuple[np.ndarray, np.ndarray] | None,
) -> Route | None:
    pad = params.clearance + seen.res
    lo = np.minimum(start, goal) - params.margin - pad
    hi = np.maximum(start, goal) + params.margin + pad
    lo[2] = max(lo[2], params.min_altitude - pad)
    res = seen.res
    while math.prod(math.ceil((h - lo_) / res) for lo_, h in zip(lo, hi, strict=False)) > params.max_cells:
        res *= 2.0
    shape = tuple(math.ceil((h - lo_) / res) for lo_, h in zip(lo, hi, strict=False))
    axes = [lo[i] + (np.arange(shape[i]) + 0.5) * res for i in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    state = seen.states(centres).reshape(shape)
    occupied = np.zeros(shape, dtype=bool)
    occ = seen.occupied_in(lo, hi)
    if len(occ):
        idx = np.clip(np.floor((occ - lo) / res).astype(np.int64), 0, np.array(shape) - 1)
        occupied[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    half = 0.5 * math.sqrt(3.0) * res  # a cell's centre to its corner (the final path is re-checked)
    dist = distance_transform_edt(~occupied) * res - half if occupied.any() else np.full(shape, np.inf)
    to_goal = np.linalg.norm(centres - goal, axis=1).reshape(shape)
    to_start = np.linalg.norm(centres - start, axis=1).reshape(shape)
    known = (state == FREE) | ((state == UNKNOWN) & (to_goal <= params.goal_radius)) | (to_start <= res)
    ok = known & (dist >= need)
    ok &= centres[:, 2].reshape(shape) >= params.min_altitude
    if fence is not None:
        ok &= _within(centres, fence).reshape(shape)
    s = _cell(start, lo, res, shape)
    g = _cell(goal, lo, res, shape)
    if s is None or g is None or not ok[g]:
        return None
    ok[s] = True
    cells = _shortest(ok, s, g)
    if cells is None:
        return None
    points = [lo + (np.array(c) + 0.5) * res for c in cells]
    points[0], points[-1] = start, goal
    path = _string_pull(points, ok, lo, res)
    clear, _ = clearance_of(seen, path, params.clearance)
    if clear < need:
        return None
    return Route(tuple(path[1:]), "free", clear)


def _within(points: np.ndarray, fence: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    lower, upper = (np.asarray(v, dtype=float) for v in fence)
    return np.all((points >= lower) & (points <= upper), axis=-1)


def _cell(p: np.ndarray, lo: np.ndarray, res: float, shape: tuple[int, ...]) -> tuple[int, int, int] | None:
    i = np.floor((p - lo) / res).astype(int)
    if np.any(i < 0) or np.any(i >= np.array(shape)):
        return None
    return int(i[0]), int(i[1]), int(i[2])


def _shortest(ok: np.ndarray, s: tuple[int, ...], g: tuple[int, ...]) -> list[tuple[int, ...]] | None:
    """Cells of a shortest 6-connected path over ``ok`` from ``s`` to ``g`` (None: unreachable)."""
    shape = ok.shape
    index = np.arange(ok.size).reshape(shape)
    rows, cols = [], []
    for axis in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        both = ok[tuple(a)] & ok[tuple(b)]
        rows.append(index[tuple(a)][both])
        cols.append(index[tuple(b)][both])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(ok.size, ok.size)).tocsr()
    source, target = int(index[s]), int(index[g])
    dist, pred = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not np.isfinite(dist[target]):
        return None
    path, node = [], target
    while node != source and node >= 0:
        path.append(node)
        node = int(pred[node])
    path.append(source)
    return [tuple(int(v) for v in np.unravel_index(n, shape)) for n in reversed(path)]


def _string_pull(points: list[np.ndarray], ok: np.ndarray, lo: np.ndarray, res: float) -> list[np.ndarray]:
    """The fewest straight legs through ``points`` whose every sample lies on an ``ok`` cell."""
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not _visible(points[i], points[j], ok, lo, res):
            j -= 1
        out.append(points[j])
        i = j
    return out


def _visible(a: np.ndarray, b: np.ndarray, ok: np.ndarray, lo: np.ndarray, res: float) -> bool:
    n = max(2, math.ceil(float(np.linalg.norm(b - a)) / (0.25 * res)) + 1)
    samples = a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]
    idx = np.floor((samples - lo) / res).astype(int)
    if np.any(idx < 0) or np.any(idx >= np.array(ok.shape)):
        return False
    return bool(np.all(ok[idx[:, 0], idx[:, 1], idx[:, 2]]))


def _fmt(p: np.ndarray | None) -> str:
    if p is None:
        return "-"
    return "(" + ", ".join(f"{float(v):.2f}" for v in np.asarray(p).reshape(3)) + ")"
