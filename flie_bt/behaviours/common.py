"""Shared parameter declarations of the FLIE behaviours, and their feedback format for a point.

Parameters that mean the same thing carry the same name in every behaviour (``d_safety``,
``position_tolerance``, ...), so a mission-wide value in YAML reaches all of them.
"""

from __future__ import annotations

import math

import numpy as np

from flie_bt.behaviours.parameters import Parameter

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

MIN_ALTITUDE = Parameter(
    "min_altitude",
    float,
    0.4,
    "m",
    0.0,
    100.0,
    doc="Never fly a view pose or an approach lower than this: not the base loop, whatever foot_height "
    "asks, nor a step whose standoff correction points down (the paper's v_x (d - d_safety) is 3-D: "
    "beside a structure lower than the camera its top edge is the POI, and the loop sank a few mm a "
    "step, to the ground in held-out gen921).",
)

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
MAX_RANGE = Parameter("max_range", float, 1.5, "m", 0.0, 50.0, doc="Farthest depth kept in P_c (optical z).")
LATERAL_LIMIT = Parameter(
    "lateral_limit", float, 1.0, "m", 0.01, 50.0, doc="Largest absolute optical x (lateral offset) kept."
)
GROUND_MASK = Parameter(
    "ground_mask", float, 0.2, "m", -10.0, 10.0, doc="Points at or below this world z are dropped."
)
VOXEL_SIZE = Parameter("voxel_size", float, 0.05, "m", 0.001, 5.0, doc="Voxel-grid leaf size.")
STRIDE = Parameter("stride", int, 1, "px", 1, 64, doc="Use every stride-th pixel of the depth image.")


def fmt_xyz(p: np.ndarray) -> str:
    """``(1.00, 2.00, 3.00)`` for feedback messages."""
    x, y, z = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return f"({x:.2f}, {y:.2f}, {z:.2f})"
