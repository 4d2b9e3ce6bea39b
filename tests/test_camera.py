"""The pinhole model and the optical-frame convention every backend relies on."""

import math

import numpy as np
import pytest

from flie_bt.perception.camera import CameraIntrinsics, optical_pose, rotation_rpy


def test_intrinsics_from_fov_reproduces_the_fov():
    k = CameraIntrinsics.from_fov(848, 480, 86.0, 57.0)
    assert math.degrees(k.hfov) == pytest.approx(86.0)
    assert math.degrees(k.vfov) == pytest.approx(57.0)


def test_optical_axis_looks_along_body_forward():
    yaw = math.pi / 2
    transform = optical_pose(np.array([1.0, 2.0, 3.0]), rotation_rpy(0.0, 0.0, yaw))
    np.testing.assert_allclose(transform[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)  # z forward = body x
    np.testing.assert_allclose(transform[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # x right
    np.testing.assert_allclose(transform[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # y down
    np.testing.assert_allclose(transform[:3, 3], [1.0, 2.0, 3.0])


def test_mount_offset_and_downward_pitch():
    transform = optical_pose(np.zeros(3), np.eye(3), np.array([0.1, 0.0, -0.05]), mount_pitch=0.3)
    np.testing.assert_allclose(transform[:3, 3], [0.1, 0.0, -0.05])
    forward = transform[:3, 2]
    assert forward[2] < 0  # positive pitch looks down
    assert math.isclose(math.asin(-forward[2]), 0.3, abs_tol=1e-12)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.1, -0.2, 2.5), (-0.4, 0.3, -3.1), (0.0, 0.0, math.pi)])
def test_the_quaternion_of_euler_angles_is_their_rotation(rpy):
    from scipy.spatial.transform import Rotation

    from flie_bt.perception.camera import quaternion_rpy

    q = quaternion_rpy(*rpy)
    assert math.isclose(sum(c * c for c in q), 1.0)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), rotation_rpy(*rpy), atol=1e-12)
