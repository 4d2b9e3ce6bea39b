"""Views back at what a finished inspection saw but never inspected (pure functions of arrays).

The loop's view poses come from the nearest point of each frame, so a cluster's loop goes round its
outside and passes the mouth of a pocket between its members; the pocket's faces are seen from there,
beyond P_c's range, and never inspected (benchmark gen901: a T's concave corner behind a low block,
its two inner faces at 0.84 of the T). :func:`look_back_views` chooses a few poses that bring them into
P_c: each d_safety out from a missed surface along the side it faces, clear of everything seen by
``clearance``, chosen greedily by how much of what is missed it would take in, and flown in
nearest-first order. A pocket narrower than d_safety + clearance has no such pose and is passed by,
as the loop passes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from flie_bt.perception.cloud import FilterParams
from flie_bt.planning.inspection import ViewPose

# Candidate poses closer than this (m) to one already generated add nothing but cost.
_CANDIDATE_SPACING = 0.2


@dataclass(frozen=True)
class LookBackParams:
    """Where a look-back pose may be and what its frame takes in.

    ``d_safety``: standoff from the missed surface; ``clearance``: least distance from a pose to
    anything seen; ``min_altitude``: the lowest pose; ``crop``: P_c's filter (its depth and lateral
    bounds decide what a frame takes in); ``hfov_deg``/``vfov_deg``: the camera's; ``min_voxels``: a view
    must take in at least this many missed voxels; ``max_views``: at most this many views.
    """

    d_safety: float = 1.0
    clearance: float = 0.8
    min_altitude: float = 0.4
    crop: FilterParams = field(default_factory=FilterParams)
    hfov_deg: float = 86.0
    vfov_deg: float = 57.0
    min_voxels: int = 8
    max_views: int = 12


def candidate_poses(
    missed: np.ndarray, facing: np.ndarray, seen: np.ndarray, params: LookBackParams
) -> list[ViewPose]:
    """Poses d_safety out from each ``missed`` voxel along its ``facing`` (horizontal unit vectors),
    at its height (no lower than ``min_altitude``), facing it, at least ``clearance`` from every
    ``seen`` voxel; one per ``_CANDIDATE_SPACING``."""
    m = np.asarray(missed, dtype=float).reshape(-1, 3)
    f = np.asarray(facing, dtype=float).reshape(-1, 2)
    ok = np.linalg.norm(f, axis=1) > 0.5
    m, f = m[ok], f[ok]
    if not len(m):
        return []
    spots = np.column_stack([m[:, :2] + params.d_safety * f, np.maximum(m[:, 2], params.min_altitude)])
    obstacles = np.asarray(seen, dtype=float).reshape(-1, 3)
    if len(obstacles):
        distance, _ = cKDTree(obstacles).query(spots, distance_upper_bound=params.clearance)
        clear = ~np.isfinite(distance)
        spots, f = spots[clear], f[clear]
    poses: list[ViewPose] = []
    kept: list[np.ndarray] = []
    for spot, toward in zip(spots, f, strict=True):
        if kept and np.min(np.linalg.norm(np.asarray(kept) - spot, axis=1)) < _CANDIDATE_SPACING:
            continue
        kept.append(spot)
        poses.append(ViewPose(spot, math.atan2(-toward[1], -toward[0])))
    return poses


def takes_in(pose: ViewPose, missed: np.ndarray, facing: np.ndarray, params: LookBackParams) -> np.ndarray:
    """Which ``missed`` voxels a level frame at ``pose`` puts into P_c: inside its depth and lateral
    crop and its vertical field of view, on a surface facing the camera."""
    m = np.asarray(missed, dtype=float).reshape(-1, 3)
    offset = m - pose.position
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    depth = offset[:, 0] * c + offset[:, 1] * s
    lateral = np.abs(-offset[:, 0] * s + offset[:, 1] * c)
    crop = params.crop
    half_h, half_v = math.radians(params.hfov_deg) / 2, math.radians(params.vfov_deg) / 2
    in_crop = (depth >= crop.min_range) & (depth <= crop.max_range)
    in_crop &= lateral <= np.minimum(crop.lateral_limit, depth * math.tan(half_h))
    in_crop &= np.abs(offset[:, 2]) <= depth * math.tan(half_v)
    toward = -(offset[:, :2] * np.asarray(facing, dtype=float).reshape(-1, 2)).sum(axis=1)
    return in_crop & (toward > 0.0)


def look_back_views(
    missed: np.ndarray,
    facing: np.ndarray,
    seen: np.ndarray,
    start: np.ndarray,
    params: LookBackParams = LookBackParams(),
) -> list[ViewPose]:
    """The views that take in most of ``missed`` (voxel centres, with the horizontal unit ``facing``
    of each), greedily, each taking in at least ``min_voxels`` not taken in by an earlier one, at most
    ``max_views``; ordered nearest first from ``start``."""
    m = np.asarray(missed, dtype=float).reshape(-1, 3)
    candidates = candidate_poses(m, facing, seen, params)
    if not candidates:
        return []
    cover = np.stack([takes_in(pose, m, facing, params) for pose in candidates])
    chosen: list[ViewPose] = []
    left = np.ones(len(m), dtype=bool)
    while len(chosen) < params.max_views:
        gains = (cover & left).sum(axis=1)
        best = int(np.argmax(gains))
        if gains[best] < params.min_voxels:
            break
        chosen.append(candidates[best])
        left &= ~cover[best]
    return nearest_first(chosen, start)


def nearest_first(poses: list[ViewPose], start: np.ndarray) -> list[ViewPose]:
    """``poses`` in the order of a nearest-neighbour tour from ``start``."""
    here = np.asarray(start, dtype=float).reshape(3)
    rest, tour = list(poses), []
    while rest:
        k = int(np.argmin([np.linalg.norm(p.position - here) for p in rest]))
        tour.append(rest.pop(k))
        here = tour[-1].position
    return tour
