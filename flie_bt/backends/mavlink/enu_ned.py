"""Every ENU/FLU ↔ NED/FRD conversion of the project, in one tested place.

The project works in world ENU (x east, y north, z up) with body FLU (x forward, y left, z up) and ZYX
Euler angles; MAVLink and PX4/ArduPilot work in local NED (x north, y east, z down) with body FRD. Both
changes of basis are fixed permutations/reflections, their own inverses:

* world: ``v_ned = T v_enu`` with ``T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]``;
* body: ``v_frd = B v_flu`` with ``B = diag(1, -1, -1)``;
* attitude: ``R_ned_frd = T R_enu_flu B``; in Euler angles (roll, pitch, yaw) this is
  (φ, −θ, π/2 − ψ), wrapped to [−π, π].

Quaternions are (w, x, y, z), MAVLink's order, and normalised with w >= 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.perception.camera import rotation_rpy

T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
B_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """A world vector (position, velocity) from ENU to NED."""
    x, y, z = np.asarray(v, dtype=float).reshape(3)
    return np.array([y, x, -z])


def ned_to_enu(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """A world vector from NED to ENU (the same swap: the map is its own inverse)."""
    return enu_to_ned(v)


def flu_to_frd(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """A body vector (rates, offsets) from FLU to FRD."""
    x, y, z = np.asarray(v, dtype=float).reshape(3)
    return np.array([x, -y, -z])


def frd_to_flu(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """A body vector from FRD to FLU."""
    return flu_to_frd(v)


def yaw_enu_to_ned(yaw: float) -> float:
    """Heading about +z from east (ENU) to heading about down from north (NED): π/2 − ψ."""
    return wrap_angle(math.pi / 2.0 - yaw)


def yaw_ned_to_enu(yaw: float) -> float:
    """The inverse of :func:`yaw_enu_to_ned` (the same formula)."""
    return wrap_angle(math.pi / 2.0 - yaw)


def rotation_enu_to_ned(r_enu_flu: np.ndarray) -> np.ndarray:
    """R_ned_frd from R_enu_flu (body-to-world rotations)."""
    return T_NED_ENU @ np.asarray(r_enu_flu, dtype=float) @ B_FRD_FLU


def rotation_ned_to_enu(r_ned_frd: np.ndarray) -> np.ndarray:
    """R_enu_flu from R_ned_frd."""
    return T_NED_ENU @ np.asarray(r_ned_frd, dtype=float) @ B_FRD_FLU


def euler_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a rotation matrix (the convention of both frames)."""
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


def euler_enu_to_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Euler angles of the same attitude, ENU/FLU → NED/FRD: (φ, −θ, π/2 − ψ)."""
    return wrap_angle(roll), wrap_angle(-pitch), yaw_enu_to_ned(yaw)


def euler_ned_to_enu(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Euler angles of the same attitude, NED/FRD → ENU/FLU (the same formula)."""
    return wrap_angle(roll), wrap_angle(-pitch), yaw_ned_to_enu(yaw)


def quaternion_from_rotation(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    m = np.asarray(r, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    qa = np.array(q)
    qa /= np.linalg.norm(qa)
    return -qa if qa[0] < 0 else qa


def rotation_from_quaternion(q: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z); normalised first."""
    w, x, y, z = np.asarray(q, dtype=float).reshape(4) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def attitude_quaternion_ned(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The SET_ATTITUDE_TARGET quaternion (NED/FRD) for an ENU/FLU attitude (ZYX roll, pitch, yaw)."""
    return quaternion_from_rotation(rotation_enu_to_ned(rotation_rpy(roll, pitch, yaw)))


def attitude_from_quaternion_ned(q: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    """ENU/FLU (roll, pitch, yaw) of a NED/FRD quaternion (w, x, y, z)."""
    return euler_from_rotation(rotation_ned_to_enu(rotation_from_quaternion(q)))
