"""The inspection planner of the paper (section 2.1, equations 1-4, Algorithm 1), as pure functions.

From the current position ``p`` and the point of interest ``p_poi`` (the nearest point of the filtered
cloud P_c) the planner builds a view frame, steps sideways by the horizontal overlap, corrects the
standoff along the view direction, climbs by the vertical overlap when the scene recognition reports
that the loop has closed, and looks at the POI again::

    v_x = (p_poi - p) / ||p_poi - p||            d = ||p_poi - p||
    v_y = n_z x v_x, normalised                  n_z = [0, 0, 1]
    v_z = v_x x v_y                              (up-pointing; the paper prints v_y x v_x, see below)
    O_h = 2 tan(α/2) d (1 - γ_h)                 O_v = 2 tan(β/2) d (1 - γ_v)
    p+  = p + v_y O_h + v_x (d - d_safety) [+ climb · v_z O_v  when visited_scene]
    ψ+  = atan2(v_x[1], v_x[0])

Choices where the paper is silent or inconsistent (each is also a README paragraph):

- **Standoff term.** The paper prints ``v_x d_safety``; its text (hold a safe inspection distance) and the
  authors' public First-Look planner mean the correction ``v_x (d - d_safety)``, which puts the MAV at
  ``d_safety`` from the POI along the view direction (exactly so when O_h = 0).
- **Vertical vector.** The paper prints ``v_z = v_y x v_x``; for a level view that vector points *down*,
  yet the mission climbs level by level (the end-of-inspection test compares the cloud's highest point
  with the next, higher altitude). We use the right-handed, up-pointing ``v_z = v_x x v_y`` (x forward,
  y left, z up, like the body's FLU frame) and scale the vertical step by ``InspectionParams.climb``:
  +1 (default) climbs, -1 reproduces the paper's printed sign (a top-down inspection). ``v_z`` is the
  camera's up vector, not world up: when the POI is above or below the MAV the step tilts with the view,
  as in the paper; its world-z component is ``climb · O_v · ||v_x horizontal||``.
- **Normalising v_y.** ``n_z x v_x`` has length ``||v_x horizontal||``, which is below 1 whenever the POI
  is above or below the MAV; the paper's formula would shrink the sideways step. We normalise it, so the
  sideways step is always O_h and the frame is orthonormal. The yaw uses the horizontal part of v_x only.
- **POI straight above or below** (v_x parallel to n_z, no horizontal part): v_y is undefined. We take
  v_y as the left of the heading ``fallback_yaw`` (the caller's current yaw), i.e.
  ``[-sin ψ_f, cos ψ_f, 0]``, and the yaw of the next pose is ``fallback_yaw`` (wrapped). This is the
  continuous limit of the general formula when the POI approaches the vertical from the heading
  ``fallback_yaw``, so the frame does not jump. The vertical step is then horizontal (v_z has no world-z
  component); the standoff correction still holds ``d_safety``.
- **POI at the MAV's position** (d = 0): there is no view direction; ``DegenerateGeometry`` is raised
  (a ``ValueError``), and the caller decides (hold position, back off, or skip the frame). In practice the
  cloud filter's minimum range (0.5 m) keeps the POI away from the camera.
- **End of inspection.** Algorithm 1 prints ``argmax(P_c[:, 3]) < p+[3]``; an argmax is an index, so we
  read it as the maximum height: the inspection is finished when no point of P_c is at or above the next
  commanded altitude (strict ``<`` as printed). An empty cloud has no point above the next altitude, so it
  also reports finished; the tree decides what an empty frame means before asking.

The functions are on the per-frame hot path, so they use plain float math (``math``) on the three
coordinates instead of ``np.cross`` and ``np.linalg.norm`` on tiny arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flie_bt.angles import wrap_angle

# Below this horizontal length of the unit view vector the POI counts as straight above or below.
_VERTICAL_TOLERANCE = 1e-12
# Below this distance (metres) the POI counts as being at the MAV's position.
_COINCIDENT_TOLERANCE = 1e-9


class DegenerateGeometry(ValueError):  # noqa: N818  (the name the README gives the case)
    """The view frame is undefined: the point of interest is at the MAV's position."""


@dataclass(frozen=True)
class InspectionParams:
    """Camera and mission parameters of the inspection planner (defaults: the paper's table 1).

    ``hfov_deg``/``vfov_deg`` are the camera's fields of view α, β in degrees; ``gamma_h``/``gamma_v``
    the overlap fractions between successive views (1 = no sideways or vertical motion); ``d_safety`` the
    standoff in metres; ``climb`` the sign (+1 or -1) of the vertical step along the up-pointing v_z.
    """

    hfov_deg: float = 86.0
    vfov_deg: float = 57.0
    gamma_h: float = 0.8
    gamma_v: float = 0.5
    d_safety: float = 1.0
    climb: float = +1.0

    def __post_init__(self) -> None:
        for name in ("hfov_deg", "vfov_deg"):
            value = getattr(self, name)
            if not (0.0 < value < 180.0):
                raise ValueError(f"{name} must be in (0, 180) degrees, got {value!r}")
        for name in ("gamma_h", "gamma_v"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        if not (self.d_safety > 0.0 and math.isfinite(self.d_safety)):
            raise ValueError(f"d_safety must be a positive distance in metres, got {self.d_safety!r}")
        if self.climb not in (1.0, -1.0):
            raise ValueError(f"climb must be +1 (climb) or -1 (the paper's printed sign), got {self.climb!r}")


def _frozen_vector(value: object, name: str) -> np.ndarray:
    array = np.array(value, dtype=float)  # a private copy, so freezing it cannot affect the caller
    if array.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {array.shape}")
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class ViewPose:
    """A view pose ξ = [p, ψ]: world position (read-only (3,) array) and yaw in [-π, π]."""

    position: np.ndarray
    yaw: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen_vector(self.position, "position"))
        object.__setattr__(self, "yaw", float(self.yaw))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ViewPose):
            return NotImplemented
        return self.yaw == other.yaw and bool(np.array_equal(self.position, other.position))

    __hash__ = None  # type: ignore[assignment]  # holds an array: equal poses compare, they do not hash


def positions(poses: Sequence[ViewPose]) -> np.ndarray:
    """The (N, 3) positions of ``poses`` (a loop's, for its path); (0, 3) for none."""
    return np.array([pose.position for pose in poses], dtype=float).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class ViewFrame:
    """The orthonormal, right-handed view frame: v_x to the POI, v_y to its left, v_z up (read-only)."""

    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray

    def __post_init__(self) -> None:
        for name in ("vx", "vy", "vz"):
            object.__setattr__(self, name, _frozen_vector(getattr(self, name), name))

    def as_matrix(self) -> np.ndarray:
        """World-from-view rotation: the columns are v_x, v_y, v_z."""
        return np.column_stack((self.vx, self.vy, self.vz))


def _frame(
    position: np.ndarray, poi: np.ndarray, fallback_yaw: float
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """The frame as floats: (d, vx..., vy..., vz..., yaw). Shared by the public functions."""
    px, py, pz = _xyz(position, "position")
    qx, qy, qz = _xyz(poi, "poi")
    dx, dy, dz = qx - px, qy - py, qz - pz
    if not all(map(math.isfinite, (dx, dy, dz))):
        raise ValueError(f"position and poi must be finite, got {position!r} and {poi!r}")
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d <= _COINCIDENT_TOLERANCE:
        raise DegenerateGeometry(f"the point of interest {poi!r} is at the MAV's position {position!r}")
    ax, ay, az = dx / d, dy / d, dz / d
    h = math.hypot(ax, ay)  # length of n_z x v_x
    if h > _VERTICAL_TOLERANCE:
        yx, yy = -ay / h, ax / h  # n_z x v_x = [-ay, ax, 0], normalised
        yaw = math.atan2(ay, ax)
    else:
        # POI straight above or below: the left of the fallback heading (the limit of the formula above).
        yaw = _wrap(fallback_yaw)
        yx, yy = -math.sin(yaw), math.cos(yaw)
        ax = ay = 0.0
        az = 1.0 if az > 0.0 else -1.0
    # v_z = v_x x v_y with v_y = [yx, yy, 0]
    zx, zy, zz = -az * yy, az * yx, ax * yy - ay * yx
    return d, ax, ay, az, yx, yy, 0.0, zx, zy, zz, yaw


def _xyz(value: object, name: str) -> list[float]:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {array.shape}")
    return array.tolist()


def _pose(x: float, y: float, z: float, yaw: float) -> ViewPose:
    """A ViewPose from floats without the validating constructor (hot path; the values are ours)."""
    position = np.array((x, y, z))
    position.flags.writeable = False
    pose = object.__new__(ViewPose)
    pose.__dict__.update(position=position, yaw=yaw)
    return pose


def _wrap(angle: float) -> float:
    angle = float(angle)
    if not math.isfinite(angle):
        raise ValueError(f"fallback_yaw must be finite, got {angle!r}")
    return float(wrap_angle(angle))


def view_frame(position: np.ndarray, poi: np.ndarray, fallback_yaw: float = 0.0) -> ViewFrame:
    """The view frame at ``position`` looking at ``poi``.

    ``fallback_yaw`` orients v_y when the POI is straight above or below (see the module notes).
    Raises ``DegenerateGeometry`` when ``poi`` is at ``position``.
    """
    _, ax, ay, az, yx, yy, yz, zx, zy, zz, _ = _frame(position, poi, fallback_yaw)
    return ViewFrame(np.array((ax, ay, az)), np.array((yx, yy, yz)), np.array((zx, zy, zz)))


def overlaps(distance: float, params: InspectionParams = InspectionParams()) -> tuple[float, float]:
    """(O_h, O_v): the sideways and vertical steps, in metres, that leave overlaps γ_h, γ_v at ``distance``.

    The footprint of the camera at distance d is 2 tan(α/2) d wide and 2 tan(β/2) d tall; moving by the
    fraction (1 - γ) of it keeps the fraction γ of the previous view in the next one.
    """
    d = float(distance)
    if not (d >= 0.0 and math.isfinite(d)):
        raise ValueError(f"distance must be a finite, non-negative length, got {distance!r}")
    o_h = 2.0 * math.tan(math.radians(params.hfov_deg) / 2.0) * d * (1.0 - params.gamma_h)
    o_v = 2.0 * math.tan(math.radians(params.vfov_deg) / 2.0) * d * (1.0 - params.gamma_v)
    return o_h, o_v


def next_view_pose(
    position: np.ndarray,
    poi: np.ndarray,
    params: InspectionParams = InspectionParams(),
    visited_scene: bool = False,
    fallback_yaw: float = 0.0,
    level: bool = False,
) -> ViewPose:
    """The next inspection view pose ξ+ = [p+, ψ+] from the current position and point of interest.

    p+ = p + v_y O_h + v_x (d - d_safety), plus climb · v_z O_v when ``visited_scene`` (the loop closed);
    ψ+ looks along the horizontal part of v_x. With ``level`` only the horizontal part of the standoff
    correction v_x (d - d_safety) is kept: the loop holds its altitude. Raises ``DegenerateGeometry``
    when ``poi`` is at ``position``.
    """
    d, ax, ay, az, yx, yy, _, zx, zy, zz, yaw = _frame(position, poi, fallback_yaw)
    o_h, o_v = overlaps(d, params)
    forward = d - params.d_safety
    px, py, pz = _xyz(position, "position")
    x = px + yx * o_h + ax * forward
    y = py + yy * o_h + ay * forward
    z = pz if level else pz + az * forward
    if visited_scene:
        up = params.climb * o_v
        x += zx * up
        y += zy * up
        z += zz * up
    return _pose(x, y, z, yaw)


def inspection_finished(cloud: np.ndarray, next_altitude: float) -> bool:
    """True when no point of ``cloud`` ((N, 3) world frame) is at or above ``next_altitude``.

    The last feasible level is done (Algorithm 1: the cloud's highest point is below the next commanded
    altitude). An empty cloud has no point above the next altitude and reports True; the cloud is
    expected finite (the filter drops NaN and Inf).
    """
    points = np.asarray(cloud, dtype=float)
    if points.size == 0:
        return True
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"cloud must have shape (N, 3), got {points.shape}")
    return bool(points[:, 2].max() < float(next_altitude))
