"""The exploration policies of the paper (section 2.2, equations 5-7, Algorithm 2), as pure functions.

The gain of a view is G = number of points in the filtered cloud P_c. The policies give the headings (E1,
E2) or poses (E3) at which the tree takes a frame and measures G; the tree then heads for the best one.

Choices where the paper is silent or inconsistent (each is also a README paragraph):

- **E1, forward half-space.** The text says E1 covers the forward view space, but equation 5 steps by the
  full FOV α, m = π/(0.5 α) times, which would turn 4 × 86° = 344°, nearly a full turn. We read m as the
  number of half-FOV steps that span the half-space: headings from yaw - π/2 to yaw + π/2 (both ends
  included) in n = ceil(π / (α/2)) equal steps of π/n ≤ α/2, so neighbouring views overlap by at least
  half the image. With α = 86°: n = 5 steps of 36°, 6 headings (the paper's rounding would give 4 steps
  of 45°, wider than α/2). The current heading itself is not repeated (its frame is the one that lost the
  structure).
- **E1 order.** One monotonic counter-clockwise sweep: first turn to the right edge (yaw - π/2), then
  step left to yaw + π/2. A MAV turning in place never reverses mid-sweep, every turn between two views is
  one small step (≤ α/2, unambiguous for the yaw controller; the first turn is π/2), and the sweep
  ends on the left, the side the inspection loop was travelling towards (v_y = n_z × v_x points left), where
  a broken surface most likely continues. The total turn is 3π/2, the minimum for a half-space that starts
  in its middle.
- **E1 after an edge stop** (``edge_check``, our extension): the face ended at a convex edge, so its
  continuation, if any, lies beyond the edge, on the side the loop was travelling towards: only yaw to
  yaw + π/2 is swept, in n = ceil(π/α) equal steps (π/(2n) ≤ α/2), the current heading excluded (its
  frame is the one that stopped at the edge). Behind is the face just inspected. Half the views: ~5 s
  instead of ~10 s at each edge.
- **E2, full turn.** m = round(2π/α) (halves round up, at least 1) equal steps of 2π/m counter-clockwise,
  starting at yaw + 2π/m and ending back at the starting heading. With α = 86° that is 4 steps of 90°,
  slightly more than α, so thin gaps of 4° between views remain at the paper's values; set a smaller α
  (or use E1's ceil) if that matters. When m = 2 (α ≥ 144°) each step is π, whose turning direction is
  ambiguous for a yaw controller.
- **E3, backtracking.** ξ_insp (the base loop's inspection poses in flight order) is replayed in reverse,
  each yaw turned by π so the camera looks away from the inspected structure, wrapped to [-π, π], and
  optionally moved ``margin`` outward: the stored poses are as old as the whole inspection, and the
  outward views need no standoff. After
  the return to base (the loop's first pose) the first E3 pose is the loop's last one, which is next to
  the base because the loop closed there.
- **Best heading.** The largest G > 0; ties go to the first in the policy's order (the least turning
  away in the sweep); None when every G is 0, i.e. nothing was seen.
- **Wrapping.** Every heading is wrapped to [-π, π] (:func:`flie_bt.angles.wrap_angle`): values already in
  range are returned unchanged, the rest go to [-π, π).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.planning.inspection import ViewPose

_TWO_PI = 2.0 * math.pi
_STEP_TOLERANCE = 1e-9  # so that α = 90° (π/(α/2) = 4 up to rounding) gives 4 steps, not 5


def _finite_yaw_and_fov(yaw: float, hfov_rad: float) -> tuple[float, float]:
    """(yaw, hfov) as floats; ValueError for a non-finite yaw or a FOV outside (0, π)."""
    yaw, hfov = float(yaw), float(hfov_rad)
    if not math.isfinite(yaw):
        raise ValueError(f"yaw must be finite, got {yaw!r}")
    if not (0.0 < hfov < math.pi):
        # A pinhole camera's FOV is below π; 86 here would be degrees passed as radians.
        raise ValueError(f"hfov_rad must be in (0, π) radians, got {hfov_rad!r}")
    return yaw, hfov


def e1_headings(yaw: float, hfov_rad: float) -> np.ndarray:
    """E1: headings across the forward half-space, yaw - π/2 to yaw + π/2, in equal steps ≤ hfov/2.

    Ordered as one counter-clockwise sweep (see the module notes); wrapped to [-π, π].
    """
    yaw, hfov = _finite_yaw_and_fov(yaw, hfov_rad)
    steps = max(1, math.ceil(math.pi / (0.5 * hfov) - _STEP_TOLERANCE))
    offsets = np.linspace(-0.5 * math.pi, 0.5 * math.pi, steps + 1)
    return wrap_angle(yaw + offsets)


def e1_edge_headings(yaw: float, hfov_rad: float) -> np.ndarray:
    """E1 after an edge stop: headings from yaw (excluded) to yaw + π/2, the loop's side (see the module
    notes), in equal steps ≤ hfov/2; wrapped to [-π, π]."""
    yaw, hfov = _finite_yaw_and_fov(yaw, hfov_rad)
    steps = max(1, math.ceil(0.5 * math.pi / (0.5 * hfov) - _STEP_TOLERANCE))
    return wrap_angle(yaw + np.arange(1, steps + 1) * (0.5 * math.pi / steps))


def e2_headings(yaw: float, hfov_rad: float) -> np.ndarray:
    """E2: a full counter-clockwise turn in m = round(2π/hfov) equal steps, yaw + 2π/m ... yaw + 2π."""
    yaw, hfov = _finite_yaw_and_fov(yaw, hfov_rad)
    m = max(1, math.floor(_TWO_PI / hfov + 0.5))
    return wrap_angle(yaw + np.arange(1, m + 1) * (_TWO_PI / m))


def e3_poses(inspection_poses: Sequence[ViewPose], margin: float = 0.0) -> list[ViewPose]:
    """E3: the base loop's inspection poses in reverse order, each turned by π to look away, wrapped,
    and moved ``margin`` metres (horizontally) along that outward heading, away from the structure."""
    out = []
    for pose in reversed(inspection_poses):
        yaw = wrap_angle(pose.yaw + math.pi)
        offset = np.array([math.cos(yaw), math.sin(yaw), 0.0]) * float(margin)
        out.append(ViewPose(np.asarray(pose.position, dtype=float) + offset, yaw))
    return out


def gain(cloud: np.ndarray | None) -> int:
    """The exploration gain G of a view: the number of points of its filtered cloud (None counts as 0)."""
    if cloud is None:
        return 0
    points = np.asarray(cloud)
    if points.size == 0:
        return 0
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"cloud must have shape (N, 3), got {points.shape}")
    return int(points.shape[0])


def best_index(gains: Sequence[int] | np.ndarray) -> int | None:
    """Index of the largest gain > 0 (the first on ties), or None when no gain is positive."""
    best, best_gain = None, 0
    for index, g in enumerate(gains):
        if g > best_gain:
            best, best_gain = index, g
    return best
