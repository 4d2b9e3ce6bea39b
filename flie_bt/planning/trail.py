"""Routes back along the flown path, the trail (pure functions).

Space the vehicle has flown through is free: it was there. When the vehicle must go back somewhere it
has been (E3 to the first pose of its backtracking, the return to the take-off point), the route follows
the flown path instead of a straight line that may cross the structure it has just flown round.

- The **trail** is the flown path sampled every ``spacing`` metres (:func:`extend_trail`).
- :func:`route_along` builds a graph on the trail's points (and on any other flown polylines, such as
  the base loop's view poses): consecutive points of a polyline are linked (the vehicle flew that
  segment), and so are any two points closer than ``link_radius``. A segment of length L between two
  points of clearance c keeps at least c - L/2 everywhere (each of its points is within L/2 of an end),
  so with the standoff at 1 m and ``link_radius`` 0.6 m a shortcut keeps ≥ 0.7 m. The shortest route
  in this graph from the point nearest ``start`` to the point nearest ``goal`` is then simplified
  (Douglas-Peucker, ``tolerance``: the simplified route stays that close to the graph's route) into a
  few waypoints. ``goal`` joins the graph at its nearest point, and ``start`` at the point nearest
  to it of the part of the graph that reaches the goal, both straight: the caller flies from where it
  is and ends where it must be.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from flie_bt.planning.inspection import ViewPose


def extend_trail(trail: np.ndarray, position: np.ndarray, spacing: float) -> np.ndarray:
    """``trail`` ((N, 3)) with ``position`` appended when it is ``spacing`` (m) or more from the last point.

    Returns ``trail`` itself when nothing is appended (callers may compare identity).
    """
    p = np.asarray(position, dtype=float).reshape(1, 3)
    points = np.asarray(trail, dtype=float).reshape(-1, 3)
    if len(points) and float(np.linalg.norm(points[-1] - p[0])) < spacing:
        return trail
    return np.vstack([points, p])


def _simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker: the fewest of ``points`` (ends kept) whose polyline stays within ``tolerance``."""
    if len(points) <= 2:
        return points
    keep = np.zeros(len(points), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        inner = points[i + 1 : j]
        t = np.clip(((inner - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(inner - (a + t[:, None] * ab), axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def route_along(
    paths: Sequence[np.ndarray],
    start: np.ndarray,
    goal: np.ndarray,
    link_radius: float = 0.6,
    tolerance: float = 0.1,
) -> list[np.ndarray]:
    """Waypoints from ``start`` to ``goal`` along the flown ``paths`` ((N_i, 3) polylines), ``goal`` last.

    The first waypoint is where the route joins the flown paths, unless the vehicle is there already
    (within ``tolerance``); the last is ``goal`` itself. With no flown points, or when ``goal``'s
    nearest flown point is also the join, the route is ``[goal]`` (straight).
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    polylines = [np.asarray(p, dtype=float).reshape(-1, 3) for p in paths]
    polylines = [p for p in polylines if len(p)]
    if not polylines:
        return [goal]
    nodes = np.vstack(polylines)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    offset = 0
    for p in polylines:
        idx = np.arange(offset, offset + len(p) - 1)
        rows.append(idx)
        cols.append(idx + 1)
        offset += len(p)
    pairs = cKDTree(nodes).query_pairs(link_radius, output_type="ndarray")
    if len(pairs):
        rows.append(pairs[:, 0])
        cols.append(pairs[:, 1])
    r, c = np.concatenate(rows).astype(int), np.concatenate(cols).astype(int)
    weights = np.linalg.norm(nodes[r] - nodes[c], axis=1) + 1e-9  # 0 would read as "no edge"
    n = len(nodes)
    graph = coo_matrix((weights, (r, c)), shape=(n, n)).tocsr()
    last = int(cKDTree(nodes).query(goal)[1])
    distances, predecessors = dijkstra(graph, directed=False, indices=last, return_predecessors=True)
    reachable = np.flatnonzero(np.isfinite(distances))  # the part of the flown paths that reaches goal
    first = int(reachable[np.argmin(np.linalg.norm(nodes[reachable] - start, axis=1))])
    chain = [first]
    while chain[-1] != last:
        chain.append(int(predecessors[chain[-1]]))
    route = _simplify(np.vstack([start, nodes[chain], goal]), tolerance)[1:]
    if len(route) > 1 and float(np.linalg.norm(route[0] - start)) <= tolerance:
        route = route[1:]
    return [np.array(p) for p in route]


def route_poses(
    waypoints: Sequence[np.ndarray], yaw: float, goal_yaw: float, turn_leg: float = 0.3
) -> list[ViewPose]:
    """The waypoints as poses, starting from heading ``yaw``: a leg longer than ``turn_leg`` (m,
    horizontal) faces the way it goes (the camera sees what is ahead), a shorter one keeps the heading;
    the last pose has ``goal_yaw``."""
    poses: list[ViewPose] = []
    heading = float(yaw)
    previous: np.ndarray | None = None
    for point in waypoints:
        p = np.asarray(point, dtype=float)
        if previous is not None:
            dx, dy = p[0] - previous[0], p[1] - previous[1]
            if math.hypot(dx, dy) > turn_leg:
                heading = math.atan2(dy, dx)
        poses.append(ViewPose(p, heading))
        previous = p
    if poses:
        poses[-1] = ViewPose(poses[-1].position, float(goal_yaw))
    return poses
