"""The approach to what exploration found: the pose short of it, backed off what lies near, and whether
flying there is worth it (pure functions; the Explore behaviours publish the result).

An approach pose is d_safety (horizontally) short of the point nearest the vehicle in the chosen view,
facing it. Parts of that view are left out of the score (finished structures, the face just inspected),
so another surface may sit nearer the pose: it is backed off towards the vehicle until d_safety from
everything seen. Backed off all the way to the vehicle while the point is farther than d_safety, the
approach is blocked: flying there changes nothing.

An approach keeps the altitude, but the view reaches down only d_safety·tan(β/2) below it at the
standoff: a part seen from afar whose top is lower than that is out of view once approached (found
from a high level, a neighbour lower than the level; held-out gen931 approached six views of a 1.0 m U
from 1.9 m, each leading nowhere, and gen901 left a 1.5 m T's open part unseen that way). Such an
approach descends to the part's top, d_safety from its point (:func:`below_view`, :func:`part_top`,
:func:`standoff_pose`): the vehicle may be nearer than that horizontally, above the part.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from flie_bt.planning.inspection import ViewPose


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


def part_top(cloud: np.ndarray, poi: np.ndarray, radius: float) -> float:
    """The highest z of ``cloud`` within ``radius`` (horizontally) of ``poi``: the top of the part
    approached, as far as the view saw it."""
    pts = np.asarray(cloud, dtype=float).reshape(-1, 3)
    near = np.linalg.norm(pts[:, :2] - np.asarray(poi, dtype=float)[:2], axis=1) <= radius
    return float(pts[near, 2].max()) if near.any() else float(np.asarray(poi, dtype=float)[2])


def below_view(top: float, altitude: float, d_safety: float, vfov_deg: float, margin_deg: float) -> bool:
    """Is a part whose top is at ``top`` below the level view from ``altitude`` at ``d_safety``, with
    ``margin_deg`` inside the view's bottom edge (the rows at its very edge are few and noisy)?"""
    reach = d_safety * math.tan(math.radians(max(vfov_deg / 2.0 - margin_deg, 0.0)))
    return float(top) < float(altitude) - reach


def standoff_pose(
    position: np.ndarray, poi: np.ndarray, d_safety: float, altitude: float, fallback_yaw: float
) -> ViewPose:
    """The pose ``d_safety`` (horizontally) from ``poi`` on the side of ``position``, at ``altitude``,
    facing it: nearer than that (above a low part), it moves back out."""
    p = np.asarray(position, dtype=float)
    q = np.asarray(poi, dtype=float)
    offset = p[:2] - q[:2]
    distance = float(np.linalg.norm(offset))
    if distance < 1e-6:
        return ViewPose(position=np.array([*p[:2], altitude]), yaw=float(fallback_yaw))
    out = offset / distance
    return ViewPose(
        position=np.array([*(q[:2] + d_safety * out), altitude]), yaw=math.atan2(-out[1], -out[0])
    )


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


def approach_blocked(
    target: ViewPose, position: np.ndarray, poi: np.ndarray, d_safety: float, tolerance: float
) -> bool:
    """Is the approach to ``poi`` from ``position`` blocked: ``target`` (backed off) within ``tolerance``
    of the vehicle while the point is farther than d_safety (plus ``tolerance``)?

    Flying there changes nothing, and what follows (a shorter, narrower look for the structure) need
    not see the point: the tree would loop explore -> approach (0 m) -> nothing in view -> explore.
    """
    moved = float(np.linalg.norm(np.asarray(target.position) - position))
    reach = float(np.linalg.norm(np.asarray(poi)[:2] - position[:2]))
    return moved < tolerance and reach > d_safety + tolerance


def near_any(poses: Iterable[ViewPose], pose: ViewPose, radius: float, max_turn: float | None = None) -> bool:
    """Is some pose of ``poses`` within ``radius`` of ``pose`` (a target tried before and failed, a view
    pose refused before near the same spot), and with ``max_turn`` (rad) also facing within that of
    it (the same thing seen from there, not another surface seen from the same spot)?"""
    here = np.asarray(pose.position, dtype=float)
    for p in poses:
        if float(np.linalg.norm(np.asarray(p.position, dtype=float) - here)) >= radius:
            continue
        if max_turn is None or abs(math.remainder(p.yaw - pose.yaw, 2.0 * math.pi)) < max_turn:
            return True
    return False
