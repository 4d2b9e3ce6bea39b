"""The scripted backend: protocol, kinematics, ray-cast geometry, textures, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.backends.scripted import Box, ScriptedBackend, World
from flie_bt.perception.camera import CameraIntrinsics
from flie_bt.platform import Backend, BackendError, FlightState, Reference

K = CameraIntrinsics.from_fov(64, 40, 86.0, 57.0)
WALL = Box(center=(3.0, 0.0, 1.5), size=(1.0, 10.0, 3.0))  # face at x = 2.5


def hover(*boxes, **kw) -> ScriptedBackend:
    return ScriptedBackend(World(boxes=boxes), intrinsics=K, start=(0.0, 0.0, 1.0), flying=True, **kw)


def test_implements_the_protocol():
    assert isinstance(hover(), Backend)


def test_takeoff_and_landing_lifecycle():
    b = ScriptedBackend(intrinsics=K)
    assert b.state().flight_state == FlightState.DISARMED
    with pytest.raises(BackendError):
        b.takeoff(1.0)
    with pytest.raises(BackendError):
        b.set_reference(Reference(np.zeros(3), 0.0))
    b.arm()
    b.takeoff(1.0)
    assert b.state().flight_state == FlightState.TAKING_OFF
    b.advance(1.0)
    assert b.state().position[2] == pytest.approx(0.5)  # climb_speed 0.5 m/s
    b.advance(1.5)
    assert b.state().flight_state == FlightState.FLYING
    b.land()
    b.advance(3.0)
    assert b.state().flight_state == FlightState.LANDED and b.state().position[2] == 0.0
    assert b.time() == pytest.approx(5.5)


def test_moves_straight_at_bounded_speed_and_turns_at_bounded_rate():
    b = hover(max_speed=1.0, max_yaw_rate=0.5)
    b.set_reference(Reference(np.array([3.0, 4.0, 1.0]), math.pi / 2))
    b.advance(1.0)
    s = b.state()
    np.testing.assert_allclose(s.position, [0.6, 0.8, 1.0])
    np.testing.assert_allclose(s.velocity, [0.6, 0.8, 0.0])
    assert s.yaw == pytest.approx(0.5)
    b.advance(10.0)
    np.testing.assert_allclose(b.state().position, [3.0, 4.0, 1.0])
    assert b.state().yaw == pytest.approx(math.pi / 2)
    assert b.path_length == pytest.approx(5.0)
    b.set_reference(Reference(np.array([3.0, 4.0, 1.0]), -math.pi + 0.1))  # shortest way: through pi
    b.advance(0.2)
    assert b.state().yaw > math.pi / 2


def test_depth_is_z_depth_of_the_analytic_geometry():
    f = hover(WALL).frame()
    assert f.depth.shape == (40, 64) and f.depth.dtype == np.float32
    valid = f.depth > 0
    # a fronto-parallel face has the same z-depth at every pixel
    wall = f.depth[valid]
    assert np.all(np.isclose(wall, 2.5, atol=1e-5) | (wall < 2.5))  # ground pixels are nearer
    assert f.depth[20, 32] == pytest.approx(2.5, abs=1e-5)
    # the bottom row sees the ground: z-depth h / tan(angle below the axis)
    angle = math.atan((39 - K.cy) / K.fy)
    assert f.depth[39, 32] == pytest.approx(1.0 / math.tan(angle), rel=1e-4)
    np.testing.assert_allclose(f.T_world_optical[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # looks along +x


def test_yawed_boxes_and_range_limits():
    diamond = Box(center=(3.0, 0.0, 1.0), size=(1.0, 1.0, 2.0), yaw=math.pi / 4)
    f = hover(diamond).frame()
    # the corner points at us; pixel 32 looks a = 0.5 / fx to the side, onto a 45-degree face
    corner, a = 3.0 - math.sqrt(0.5), (32 - K.cx) / K.fx
    assert f.depth[20, 32] == pytest.approx(corner / (1 - a), abs=1e-5)
    far = hover(Box(center=(20.0, 0.0, 1.0), size=(1, 1, 2)), max_depth=10.0).frame()
    assert far.depth[20, 32] == 0.0
    near = hover(Box(center=(0.6, 0.0, 1.0), size=(0.2, 2, 2)), min_depth=0.4).frame()
    assert near.depth[20, 32] == pytest.approx(0.5)  # 0.5 m: fine; dropout only below 0.4
    assert hover(Box(center=(0.6, 0.0, 1.0), size=(0.2, 2, 2)), min_depth=0.6).frame().depth[20, 32] == 0


def test_texture_is_deterministic_and_differs_between_faces():
    a = hover(WALL).frame().rgb
    b = hover(WALL).frame().rgb
    np.testing.assert_array_equal(a, b)
    other = hover(Box(center=(3.0, 0.0, 1.5), size=(1.0, 10.0, 3.0), texture=5)).frame().rgb
    assert np.abs(a.astype(int) - other.astype(int)).mean() > 20
    sky = hover().frame()
    assert (sky.depth[:20] == 0).all()  # nothing above the horizon


def test_collisions_fail_the_vehicle_and_clearance_is_tracked():
    b = hover(WALL)
    b.set_reference(Reference(np.array([3.0, 0.0, 1.0]), 0.0))
    b.advance(5.0)
    assert b.state().flight_state == FlightState.FAILED
    assert b.true_position[0] == pytest.approx(2.5 - 0.15, abs=0.06)
    assert b.min_clearance < 0.15
    assert WALL.distance(np.array([3.0, 0.0, 1.5])) == pytest.approx(-0.5)


def test_drift_moves_the_estimate_not_the_truth():
    b = hover(WALL, drift=(0.1, 0.0, 0.0))
    b.advance(2.0)
    np.testing.assert_allclose(b.state().position, [0.2, 0.0, 1.0])
    np.testing.assert_allclose(b.true_position, [0.0, 0.0, 1.0])
    f = b.frame()
    assert f.T_world_optical[0, 3] == pytest.approx(0.2)
    assert f.depth[20, 32] == pytest.approx(2.5, abs=1e-5)  # rendered from the truth


def test_noise_is_seeded_and_faults_inject():
    a = hover(WALL, depth_noise=0.01, seed=3).frame().depth
    b = hover(WALL, depth_noise=0.01, seed=3).frame().depth
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[20], 2.5)
    s = hover(WALL)
    s.faults.no_frames = True
    assert s.frame() is None
    s.faults.no_frames = False
    s.faults.blank_frames = 1
    assert (s.frame().depth == 0).all() and (s.frame().depth > 0).any()
    s.faults.raise_on.add("state")
    with pytest.raises(BackendError):
        s.state()
    s.close()
    s.close()
    with pytest.raises(BackendError):
        s.advance(0.1)


def test_bad_boxes_are_rejected():
    with pytest.raises(ValueError):
        Box(center=(0, 0, 0), size=(1, 0, 1))
