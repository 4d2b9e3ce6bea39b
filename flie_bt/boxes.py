"""Signed distances to yawed boxes: the one formula for the world's blocks (a pure leaf: numpy only).

The simulation's clearance and a world's :class:`~flie_bt.backends.pybullet.world.Box` use it, and so do
the report's metrics, which may not import a backend (DESIGN.md §1): so it lives here, below both, as
:mod:`flie_bt.angles` does.
"""

from __future__ import annotations

import numpy as np


def box_signed_distances(
    points: np.ndarray, centers: np.ndarray, halves: np.ndarray, yaws: np.ndarray
) -> np.ndarray:
    """Signed distance (m) from each point (N, 3) to each box (K centres, half sizes, yaws about +z):
    (N, K), negative inside."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    halves = np.asarray(halves, dtype=float).reshape(-1, 3)
    yaws = np.asarray(yaws, dtype=float).reshape(-1)
    c, s = np.cos(yaws), np.sin(yaws)
    d = np.asarray(points, dtype=float).reshape(-1, 1, 3) - centers
    local = np.stack((c * d[..., 0] + s * d[..., 1], c * d[..., 1] - s * d[..., 0], d[..., 2]), axis=-1)
    q = np.abs(local) - halves
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def nearest_box_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Signed distance (m) of each point (N, 3) to the nearest of ``boxes`` (K, 7: centre, full size,
    yaw), negative inside one; one box at a time, so a long path and many blocks stay (N,) in memory."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    best = np.full(len(p), np.inf)
    for box in np.asarray(boxes, dtype=float).reshape(-1, 7):
        best = np.minimum(best, box_signed_distances(p, box[:3], box[3:6] / 2.0, box[6:])[:, 0])
    return best
