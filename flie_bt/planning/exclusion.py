"""What of a cloud does not count: the surroundings of finished structures' POIs, and for E1 the face
just inspected and whatever lies beyond the widest gap it bridges (pure functions of arrays).

POIs are surface points (the point of P_c nearest the camera at each view), so the surroundings of a
POI are a vertical cylinder around it: they cover the whole face between levels, below the base loop
down to the ground mask, and up to the top, whatever the altitude at which the structure is seen again.
"""

from __future__ import annotations

import numpy as np


def exclude_near(cloud: np.ndarray, pois: np.ndarray | None, radius: float) -> np.ndarray:
    """Points of ``cloud`` whose *horizontal* distance to every POI in ``pois`` is at least ``radius``.

    Why horizontal: POIs of a finished structure are the surface points seen at each level, so a vertical
    cylinder around each one covers the whole face between levels, below the base loop down to the
    ground mask, and up to the top, whatever the altitude at which the structure is seen again.
    """
    points = np.asarray(cloud, dtype=float).reshape(-1, 3)
    if pois is None or radius <= 0 or points.shape[0] == 0:
        return points
    centres = np.asarray(pois, dtype=float).reshape(-1, 3)
    if centres.shape[0] == 0:
        return points
    keep = np.ones(points.shape[0], dtype=bool)
    r2 = radius * radius
    for start in range(0, centres.shape[0], 256):  # bounded memory for long missions
        block = centres[start : start + 256, :2]
        d2 = ((points[:, None, :2] - block[None, :, :]) ** 2).sum(axis=2)
        keep &= (d2 >= r2).all(axis=1)
    return points[keep]


def facing_pois(pois: np.ndarray, views: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The POIs whose face ``position`` is in front of: those seen (from ``views``, one per POI) on the
    same side of their face as ``position`` is now.

    The direction from a POI to where it was seen from is its face's outward normal (the POI is the
    point nearest the camera). Seen from behind that face, what lies around the POI is another face:
    the far side of a wall thinner than any exclusion radius around it.
    """
    q = np.asarray(pois, dtype=float).reshape(-1, 3)
    if len(q) == 0:
        return q
    normals = np.asarray(views, dtype=float).reshape(-1, 3)[:, :2] - q[:, :2]
    here = np.asarray(position, dtype=float).reshape(3)[:2] - q[:, :2]
    return q[(normals * here).sum(axis=1) > 0.0]


def within_gap(cloud: np.ndarray, last_poi: np.ndarray, max_gap: float) -> np.ndarray:
    """Points of ``cloud`` within ``max_gap`` (horizontally) of ``last_poi``, where the surface broke
    off: the widest gap E1 bridges, so that it does not jump to another structure."""
    reach = np.linalg.norm(cloud[:, :2] - last_poi[:2], axis=1)
    return cloud[reach <= max_gap]


def continuation(
    cloud: np.ndarray,
    position: np.ndarray,
    level_pois: np.ndarray,
    level_views: np.ndarray,
    level_radius: float | None,
    max_gap: float,
) -> np.ndarray:
    """What of ``cloud`` (seen from ``position``) may continue the loop in progress, whose POIs and
    views so far are ``level_pois`` and ``level_views``: less the surface around the POIs whose face is
    in front (``level_radius``; None = keep it), and within ``max_gap`` of the last POI (0 = any).

    A POI seen from the other side of its face than ``position`` is not excluded (the far side of a
    wall thinner than the radius still counts); without one view per POI every POI is.
    """
    level = np.asarray(level_pois, dtype=float).reshape(-1, 3)
    if level_radius is not None:
        views = np.asarray(level_views, dtype=float).reshape(-1, 3)
        faced = facing_pois(level, views, position) if len(views) == len(level) else level
        cloud = exclude_near(cloud, faced, level_radius)
    if max_gap > 0 and len(level) and len(cloud):
        cloud = within_gap(cloud, level[-1], max_gap)
    return cloud
