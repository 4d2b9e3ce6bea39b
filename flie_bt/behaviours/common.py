"""Shared parameter declarations and small helpers of the FLIE behaviours.

Parameters that mean the same thing carry the same name in every behaviour (``d_safety``,
``position_tolerance``, ...), so a mission-wide value in YAML reaches all of them.
"""

from __future__ import annotations

import math

import numpy as np

from flie_bt.behaviours.parameters import Parameter
from flie_bt.planning.inspection import ViewPose

# --- motion ---------------------------------------------------------------------------------------------
POSITION_TOLERANCE = Parameter(
    "position_tolerance", float, 0.1, "m", 0.01, 5.0, doc="A pose is reached within this distance."
)
YAW_TOLERANCE = Parameter(
    "yaw_tolerance", float, 0.1, "rad", 0.005, math.pi, doc="A pose is reached within this yaw error."
)
SETTLE_TIME = Parameter(
    "settle_time",
    float,
    0.3,
    "s",
    0.0,
    30.0,
    doc="Time to stay within tolerance before a pose counts as reached.",
)
TIMEOUT = Parameter(
    "timeout",
    float,
    60.0,
    "s",
    0.0,
    3600.0,
    doc="Give up (FAILURE) when a pose is not reached in this time; 0 = never.",
)
MOTION = (POSITION_TOLERANCE, YAW_TOLERANCE, SETTLE_TIME, TIMEOUT)

# --- routes along the flown path (planning.trail) --------------------------------------------------------
LINK_RADIUS = Parameter(
    "link_radius",
    float,
    0.6,
    "m",
    0.0,
    5.0,
    doc="A route may cut between two flown points this close (it keeps clearance - radius/2).",
)
ROUTE_TOLERANCE = Parameter(
    "route_tolerance",
    float,
    0.1,
    "m",
    0.0,
    1.0,
    doc="A route's legs stay this close to the flown path (fewer waypoints the larger).",
)
ROUTE = (LINK_RADIUS, ROUTE_TOLERANCE)

# --- geometry of the paper (table 1) ---------------------------------------------------------------------
D_SAFETY = Parameter("d_safety", float, 1.0, "m", 0.2, 20.0, doc="Standoff distance to the structure.")
HFOV = Parameter("hfov_deg", float, 86.0, "deg", 1.0, 179.0, doc="α, horizontal field of view of the camera.")
VFOV = Parameter("vfov_deg", float, 57.0, "deg", 1.0, 179.0, doc="β, vertical field of view of the camera.")
GAMMA_H = Parameter("gamma_h", float, 0.8, "", 0.0, 0.99, doc="γ_h, horizontal overlap factor.")
GAMMA_V = Parameter("gamma_v", float, 0.5, "", 0.0, 0.99, doc="γ_v, vertical overlap factor.")
CLIMB = Parameter(
    "climb",
    float,
    1.0,
    "",
    choices=(1.0, -1.0),
    doc="Sign of the vertical step along world up (+1 climbs; -1 is the paper's printed v_z = v_y × v_x).",
)
EXCLUDE_RADIUS = Parameter(
    "exclude_radius",
    float,
    0.5,
    "m",
    0.0,
    20.0,
    doc="Ignore cloud points within this horizontal distance of a finished structure's POIs; 0 = off.",
)

# --- point-cloud filter (exploration's own, longer-range filter) ------------------------------------------
MIN_RANGE = Parameter("min_range", float, 0.5, "m", 0.0, 50.0, doc="Nearest depth kept (optical z).")
LATERAL_LIMIT = Parameter(
    "lateral_limit", float, 1.0, "m", 0.01, 50.0, doc="Largest absolute optical x (lateral offset) kept."
)
GROUND_MASK = Parameter(
    "ground_mask", float, 0.2, "m", -10.0, 10.0, doc="Points at or below this world z are dropped."
)
VOXEL_SIZE = Parameter("voxel_size", float, 0.05, "m", 0.001, 5.0, doc="Voxel-grid leaf size.")
STRIDE = Parameter("stride", int, 1, "px", 1, 64, doc="Use every stride-th pixel of the depth image.")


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


def approach_pose(position: np.ndarray, poi: np.ndarray, d_safety: float, fallback_yaw: float) -> ViewPose:
    """The pose ``d_safety`` (horizontally) short of ``poi`` on the line from ``position``, facing it.

    Keeps the current altitude; if the vehicle is already within ``d_safety`` it only turns to face the
    point (never flies backwards toward something unseen).
    """
    p = np.asarray(position, dtype=float)
    offset = np.asarray(poi, dtype=float)[:2] - p[:2]
    distance = float(np.linalg.norm(offset))
    if distance < 1e-6:
        return ViewPose(position=p.copy(), yaw=float(fallback_yaw))
    direction = offset / distance
    advance = max(distance - d_safety, 0.0)
    goal = p.copy()
    goal[:2] += direction * advance
    return ViewPose(position=goal, yaw=math.atan2(direction[1], direction[0]))


def back_off(target: ViewPose, start: np.ndarray, points: np.ndarray, clearance: float) -> ViewPose:
    """``target`` moved back along the line towards ``start`` until it is ``clearance`` from ``points``.

    Why: an approach pose is d_safety short of *one* point (the nearest of the scored cloud); with parts
    of the view left out of the score (finished structures, the face just inspected), another surface
    may sit closer to it. Steps of 5 cm; never beyond ``start`` (where the vehicle already is).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    goal = np.asarray(target.position, dtype=float)
    back = np.asarray(start, dtype=float) - goal
    length = float(np.linalg.norm(back))
    if len(pts) == 0 or length < 1e-6:
        return target
    best, best_gap = goal, -1.0
    for s in np.append(np.arange(0.0, length, 0.05), length):
        candidate = goal + back * (s / length)
        gap = float(np.min(np.linalg.norm(pts - candidate, axis=1)))
        if gap >= clearance:
            return ViewPose(position=candidate, yaw=target.yaw)
        if gap > best_gap:
            best, best_gap = candidate, gap
    return ViewPose(position=best, yaw=target.yaw)  # nowhere clear: the clearest point of the line


def fmt_xyz(p: np.ndarray) -> str:
    """``(1.00, 2.00, 3.00)`` for feedback messages."""
    x, y, z = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return f"({x:.2f}, {y:.2f}, {z:.2f})"
