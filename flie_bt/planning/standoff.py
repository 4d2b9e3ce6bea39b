"""Where the next view pose may go: d_safety from what this frame shows, and from what was seen before.

The paper's step holds d_safety to the current POI only. :func:`hold_standoff` moves a planned pose
horizontally so that the point of P_c nearest to it is d_safety away (wrapping around an edge it is
pulled in, facing a protrusion pushed out). Given the safety layer's occupied voxels near the camera
(``SensorFrame.obstacles``), it does the same for a *seen* obstacle that P_c does not hold and that is
nearer than P_c's nearest point: the next wing at a concave corner, nearer than P_c's minimum range or
outside its lateral bound. Pushed off one wall the pose may come nearer another, so that case repeats
(a few times, each push from the nearest) and the pose settles d_safety from both walls of the corner.

:func:`pass_narrow_gap` turns the loop's step when no standoff pose exists where it leads (wrapping
around an arm's end into a yard narrower than 2·d_safety): the step crosses the yard's mouth to the next
arm, and the loop passes the yard by instead of entering it. Where no turn helps either (a passage
between the structure and a neighbour, narrower than 2·d_safety all along), the step goes on through
it at the largest standoff the passage leaves, down to a floor: the loop keeps following its face.

Pure functions of arrays; the behaviour (Inspect) keeps no state for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.perception.cloud import nearest_point
from flie_bt.planning.exploration import wrap_angle


@dataclass(frozen=True)
class Standoff:
    """A view pose's position after the standoff correction, and the seen point (of P_c or a seen
    obstacle) the last correction was taken from, if one was: when it lies well off the view direction
    it is a concave corner's next wing, the face to follow from here on (:func:`corner_turn`)."""

    position: np.ndarray
    decided_by: np.ndarray | None = None


PUSHES = 4  # pushes off seen obstacles at most (a corner settles in two)
TURN_STEP_DEG = 15.0  # pass_narrow_gap turns the loop's step by multiples of this
SQUEEZE_STEP = 0.05  # m: pass_narrow_gap lowers the standoff in a passage by multiples of this


def _nearest(points: np.ndarray | None, target: np.ndarray) -> tuple[np.ndarray | None, float]:
    if points is None or len(points) == 0:
        return None, math.inf
    q = nearest_point(points, target)
    if q is None:
        return None, math.inf
    q = np.asarray(q, dtype=float)
    return q, float(np.linalg.norm(q - target))


def _push(target: np.ndarray, q: np.ndarray, d_safety: float) -> np.ndarray:
    """``target`` moved horizontally, away from or towards ``q``, to d_safety from it (3-D, the vertical
    offset kept); unchanged when ``q`` is straight above/below or d_safety or more above/below."""
    offset = target - q
    horizontal = float(math.hypot(offset[0], offset[1]))
    if horizontal < 1e-6 or abs(offset[2]) >= d_safety:
        return target
    wanted = math.sqrt(d_safety * d_safety - offset[2] * offset[2])
    moved = target.copy()
    moved[:2] = q[:2] + offset[:2] * (wanted / horizontal)
    return moved


def clear_of(target: np.ndarray, point: np.ndarray, distance: float) -> np.ndarray:
    """``target`` moved horizontally straight away from ``point`` to ``distance`` from it (the vertical
    offset kept): a view pose the safety layer refused as too near a seen obstacle, moved just clear."""
    return _push(
        np.asarray(target, dtype=float).reshape(3), np.asarray(point, dtype=float).reshape(3), distance
    )


def hold_standoff(
    target: np.ndarray,
    cloud: np.ndarray,
    d_safety: float,
    obstacles: np.ndarray | None = None,
    resolution: float = 0.1,
) -> Standoff:
    """``target`` moved so that the nearest of P_c (``cloud``) and of the seen ``obstacles`` is d_safety
    away (see the module docstring). An obstacle counts only when it is nearer than P_c's nearest point
    by more than ``resolution`` (the voxel size: a voxel centre of a surface P_c already holds is up to
    that far off it) and nearer than d_safety; without one the result is the single P_c correction. A
    push off an obstacle is kept only when it leaves the pose clearer than before (never through a wall
    into a narrower place)."""
    pose = np.asarray(target, dtype=float).reshape(3).copy()
    q, dist = _nearest(cloud, pose)
    decided_by = None
    clear = clearance(pose, cloud, obstacles)
    for _ in range(PUSHES):
        o, o_dist = _nearest(obstacles, pose)
        if o is None or o_dist >= min(dist - resolution, d_safety - resolution):
            break
        pushed = _push(pose, o, d_safety)
        pushed_clear = clearance(pushed, cloud, obstacles)
        if pushed_clear <= clear:
            break
        pose, decided_by, clear = pushed, o, pushed_clear
        q = None
        _, dist = _nearest(cloud, pose)
    if q is not None:  # no seen obstacle nearer than P_c: the paper's correction, from P_c
        pose, decided_by = _push(pose, q, d_safety), q
    return Standoff(pose, decided_by)


def clearance(point: np.ndarray, cloud: np.ndarray, obstacles: np.ndarray | None = None) -> float:
    """Distance (m) from ``point`` to the nearest of P_c and the seen obstacles (inf without either)."""
    p = np.asarray(point, dtype=float).reshape(3)
    return min(_nearest(cloud, p)[1], _nearest(obstacles, p)[1])


def pass_narrow_gap(
    position: np.ndarray,
    target: np.ndarray,
    cloud: np.ndarray,
    d_safety: float,
    obstacles: np.ndarray | None,
    tolerance: float,
    max_turn_deg: float = 90.0,
    min_standoff: float | None = None,
) -> Standoff:
    """The standoff-held ``target``; when that cannot keep ``d_safety − tolerance`` from what was seen
    (it wraps around an edge into a gap too narrow to hold the standoff in), the loop's step
    (``target − position``, horizontal) turned by the least angle, in 15° steps up to ``max_turn_deg``
    either way, that gives a pose which can: the step across the gap's mouth instead of into it. The
    turned step must take the loop on (half a step at least, forwards) and not pass nearer than
    d_safety/2 to anything seen. When no turn gives a pose, the step itself at the largest standoff
    d ≥ ``min_standoff`` (below d_safety, in 5 cm steps) whose pose keeps d − ``tolerance`` from
    everything seen: through a passage between two structures, midway. Failing that too, the paper's
    correction from P_c alone (as without a map: the safety layer then decides)."""
    start = np.asarray(position, dtype=float).reshape(3)
    goal = np.asarray(target, dtype=float).reshape(3)
    held = hold_standoff(goal, cloud, d_safety, obstacles)
    if obstacles is None or len(obstacles) == 0:
        return held
    wanted = d_safety - tolerance
    if clearance(held.position, cloud, obstacles) >= wanted:
        return held
    step = goal - start
    for turn in np.arange(TURN_STEP_DEG, max_turn_deg + 1e-9, TURN_STEP_DEG):
        best, best_clear = None, wanted
        for sign in (1.0, -1.0):
            a = math.radians(sign * turn)
            c, s = math.cos(a), math.sin(a)
            turned = start + np.array([c * step[0] - s * step[1], s * step[0] + c * step[1], step[2]])
            candidate = hold_standoff(turned, cloud, d_safety, obstacles)
            clear = clearance(candidate.position, cloud, obstacles)
            if (
                clear >= best_clear
                and _advances(start, candidate.position, step)
                and _passable(start, candidate.position, cloud, obstacles, 0.5 * d_safety)
            ):
                best, best_clear = candidate, clear
        if best is not None:
            return Standoff(best.position)  # across a mouth: the view stays on the face it follows
    squeezed = _through_passage(start, goal, cloud, d_safety, obstacles, tolerance, min_standoff)
    if squeezed is not None:
        return squeezed
    return hold_standoff(goal, cloud, d_safety)


def _through_passage(
    start: np.ndarray,
    goal: np.ndarray,
    cloud: np.ndarray,
    d_safety: float,
    obstacles: np.ndarray,
    tolerance: float,
    min_standoff: float | None,
) -> Standoff | None:
    """``goal`` held at the largest standoff from ``min_standoff`` up to d_safety that the seen space
    leaves room for, or None (no floor given, or even the floor does not fit)."""
    if min_standoff is None:
        return None
    for d in np.arange(d_safety - SQUEEZE_STEP, min_standoff - 1e-9, -SQUEEZE_STEP).tolist():
        candidate = hold_standoff(goal, cloud, d, obstacles)
        if (
            clearance(candidate.position, cloud, obstacles) >= d - tolerance
            and _advances(start, candidate.position, goal - start)
            and _passable(start, candidate.position, cloud, obstacles, min(0.5 * d_safety, d - tolerance))
        ):
            return Standoff(candidate.position)  # the view stays on the face it follows
    return None


def corner_turn(standoff: Standoff, yaw: float, min_turn_deg: float) -> float | None:
    """The yaw facing the point that decided ``standoff`` when it lies more than ``min_turn_deg`` off
    the planned view ``yaw``, else None.

    Along a face the correction's point is straight ahead, and wrapping around a convex edge it turns
    by atan(O_h/d) ≈ 20° a step; at a concave corner it is the next wing, about 90° off. Without the
    turn the next step again leads into that wing, is pushed back, and the loop stands still.
    """
    point = standoff.decided_by
    if point is None:
        return None
    dx, dy = float(point[0] - standoff.position[0]), float(point[1] - standoff.position[1])
    if math.hypot(dx, dy) < 1e-6:
        return None
    facing = math.atan2(dy, dx)
    if abs(float(wrap_angle(facing - yaw))) <= math.radians(min_turn_deg):
        return None
    return facing


def _advances(start: np.ndarray, end: np.ndarray, step: np.ndarray) -> bool:
    """Does the move from ``start`` to ``end`` take the loop on (horizontally): at least half the
    planned ``step``'s length, and forwards along it? A turned or squeezed step that the standoff
    correction pulls back to where the vehicle is, or behind it, leaves the loop standing still."""
    moved, planned = end[:2] - start[:2], step[:2]
    length = float(np.linalg.norm(planned))
    return float(np.linalg.norm(moved)) >= 0.5 * length and float(np.dot(moved, planned)) > 0.0


def _passable(
    start: np.ndarray, end: np.ndarray, cloud: np.ndarray, obstacles: np.ndarray, margin: float
) -> bool:
    """The straight step from ``start`` to ``end`` keeps ``margin`` from everything seen (it does not
    cut through a wall to a clear place behind it)."""
    n = max(2, math.ceil(float(np.linalg.norm(end - start)) / 0.1) + 1)
    steps = np.linspace(0.0, 1.0, n)
    return all(clearance(start + t * (end - start), cloud, obstacles) >= margin for t in steps)
