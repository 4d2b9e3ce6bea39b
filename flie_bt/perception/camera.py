"""Pinhole camera model shared by the simulated D455 and the real RealSense.

Frames: the *optical* frame is OpenCV's and RealSense's (x right, y down, z forward along the view).
A camera pose is the 4x4 homogeneous transform ``T_world_optical`` that maps optical-frame points
to world ENU (z up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float) -> CameraIntrinsics:
        """Intrinsics of an ideal camera with the given horizontal and vertical fields of view."""
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        fy = (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def hfov(self) -> float:
        """Horizontal field of view in radians."""
        return 2.0 * math.atan((self.width / 2.0) / self.fx)

    @property
    def vfov(self) -> float:
        """Vertical field of view in radians."""
        return 2.0 * math.atan((self.height / 2.0) / self.fy)


# Rotation from the body frame's forward-looking camera axes (x forward, y left, z up: FLU)
# to the optical frame (x right, y down, z forward): columns are the optical axes in FLU.
R_FLU_OPTICAL = np.array(
    [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
)


def quaternion_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the world-from-body rotation of ZYX Euler angles (as :func:`rotation_rpy`)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """World-from-body rotation for ZYX (yaw, pitch, roll) Euler angles, ENU/FLU convention."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def optical_pose(
    body_position: np.ndarray,
    body_rotation: np.ndarray,
    mount_translation: np.ndarray | None = None,
    mount_pitch: float = 0.0,
) -> np.ndarray:
    """``T_world_optical`` of a camera mounted on the body.

    ``mount_translation`` is the camera centre in the body (FLU) frame, ``mount_pitch`` a downward tilt
    in radians (positive looks down). ``body_rotation`` is world-from-body (FLU).
    """
    t_mount = np.zeros(3) if mount_translation is None else np.asarray(mount_translation, dtype=float)
    r_body_cam = rotation_rpy(0.0, mount_pitch, 0.0) @ R_FLU_OPTICAL
    transform = np.eye(4)
    transform[:3, :3] = body_rotation @ r_body_cam
    transform[:3, 3] = np.asarray(body_position, dtype=float) + body_rotation @ t_mount
    return transform
