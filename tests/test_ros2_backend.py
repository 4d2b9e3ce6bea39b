"""The ``type: ros2`` backend flies the loopback vehicle through ROS 2 alone: pose and camera in on the
mocap and RealSense topics, PoseStamped setpoints out on /mavros/setpoint_position/local (the loopback
stands in for MAVROS); the pilot arms and switches to OFFBOARD over MAVLink, as on a vehicle. Free-run
(wall clock), a short flight: take off, fly to a point, land."""

import time

import numpy as np
import pytest

pytest.importorskip("pymavlink")  # the `vehicle` extra
pytest.importorskip("rclpy")  # the `ros2` extra

from flie_bt.backends.mavlink import px4
from flie_bt.backends.mavlink.link import mavlink, mavutil
from flie_bt.backends.pybullet import CameraParams
from flie_bt.platform import BackendError, FlightState, Reference
from flie_bt.ros2.backend import Ros2Backend, Ros2BackendParams
from flie_bt.ros2.params import Ros2Params
from flie_bt.vehicle_sim.sim import VehicleSim

WORLD = "missions/worlds/single_structure.yaml"
DOMAIN = 82


def fly_until(backend, what, predicate, timeout):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what} (state {backend.state()})")
        backend.advance(0.1)


def test_the_ros2_backend_flies_through_setpoint_position_local():
    ros2 = Ros2Params(domain_id=DOMAIN)
    sim = VehicleSim(WORLD, lockstep=False, camera=CameraParams(width=64, height=40), ros2=ros2,
                     ros2_camera_rate=4.0).start()  # fmt: skip
    backend = None
    try:
        backend = Ros2Backend(ros2, Ros2BackendParams(ground_z=sim.airframe.ground_z))
        start = backend.state().position.copy()
        backend.arm()
        backend.advance(0.5)  # the setpoint stream PX4 wants before OFFBOARD
        pilot = mavutil.mavlink_connection(sim.mavlink_address, source_system=255, source_component=190)
        pilot.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        pilot.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        pilot.mav.command_long_send(1, 1, px4.MAV_CMD_DO_SET_MODE, 0, *px4.set_mode_params("OFFBOARD"))
        fly_until(backend, "armed in OFFBOARD", lambda: sim.armed and sim.mode == "OFFBOARD", 5.0)
        backend.takeoff(1.0)
        fly_until(backend, "take-off", lambda: backend.state().flight_state is FlightState.FLYING, 15.0)
        goal = start + np.array([0.8, 0.4, 0.0])
        goal[2] = sim.airframe.ground_z + 1.2
        backend.set_reference(Reference(goal, 0.3))
        fly_until(backend, "the goal", lambda: np.linalg.norm(backend.state().position - goal) < 0.15, 15.0)
        fly_until(
            backend,
            "the goal's yaw (ENU, about +z from +x)",
            lambda: abs(backend.state().yaw - 0.3) < 0.1,
            10.0,
        )
        frame = backend.frame()
        assert frame is not None and frame.depth.shape == (40, 64)
        backend.land()
        fly_until(backend, "landed", lambda: backend.state().flight_state is FlightState.LANDED, 20.0)
        assert sim.counters.setpoints > 20 * 5 and not sim.rejected and sim.mode == "OFFBOARD"
        assert backend.sent >= sim.counters.setpoints * 0.9  # every published setpoint reached it
        pilot.close()
    finally:
        if backend is not None:
            backend.close()
        sim.stop()


def test_no_pose_no_backend():
    with pytest.raises(BackendError, match="no pose on /nobody/pose"):
        Ros2Backend(Ros2Params(domain_id=DOMAIN, pose_topic="/nobody/pose"),
                    Ros2BackendParams(connect_timeout=0.5, camera=False))  # fmt: skip
    with pytest.raises(ValueError, match="> 2 Hz"):
        Ros2BackendParams(control_rate=1.0)


def test_a_ros2_mission_section_is_checked_key_by_key(tmp_path):
    from flie_bt.trees import check_mission

    text = (
        "version: 1\nbackend:\n  type: ros2\n  control_rat: 20\n"
        "  ros2: {pose_typ: pose, setpoint_topic: /mavros/setpoint_position/local}\n"
        "tree:\n  type: Sequence\n  children: []\n"
    )
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    _, errors, _ = check_mission(str(path))
    text = "\n".join(e.format() for e in errors)
    assert "backend.control_rat" in text and "control_rate" in text
    assert "backend.ros2.pose_typ" in text and "pose_type" in text
