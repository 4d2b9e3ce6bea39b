"""The loopback flight controller holds PX4's offboard rules: stream before OFFBOARD, drop out when the
stream stops, reject malformed setpoints, acknowledge commands, stream telemetry (127.0.0.1, lock-step)."""

import math

import numpy as np
import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.angles import wrap_angle
from flie_bt.backends.mavlink import enu_ned, px4
from flie_bt.backends.mavlink.link import mavlink
from flie_bt.backends.pybullet import CameraParams
from flie_bt.vehicle_sim.loopback import RawClient
from flie_bt.vehicle_sim.sim import VehicleSim

WORLD = "missions/worlds/single_structure.yaml"
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
MODE = px4.MAV_CMD_DO_SET_MODE
POS_MASK = (0b111 << 3) | (0b111 << 6) | (1 << 11)


@pytest.fixture
def fc():
    sim = VehicleSim(WORLD, camera=CameraParams(width=64, height=40)).start()
    client = RawClient(sim)
    yield sim, client
    client.close()
    sim.stop()


def position_setpoint(client, position_enu, yaw_enu=0.0, mask=POS_MASK, frame=mavlink.MAV_FRAME_LOCAL_NED):
    x, y, z = enu_ned.enu_to_ned(position_enu)
    client.mav.mav.set_position_target_local_ned_send(
        0, 1, 1, frame, mask, x, y, z, 0, 0, 0, 0, 0, 0, enu_ned.yaw_enu_to_ned(yaw_enu), 0
    )


def attitude_setpoint(client, q, thrust=0.5, mask=0b111):
    client.mav.mav.set_attitude_target_send(0, 1, 1, mask, list(q), 0, 0, 0, thrust)


def test_streams_heartbeat_attitude_and_local_position(fc):
    sim, client = fc
    client.step(1.0)
    kinds = [m.get_type() for m in client.messages]
    assert kinds.count("HEARTBEAT") == 2  # 1 Hz: at t = 0.05 and t = 1.0
    assert kinds.count("ATTITUDE") == 20 and kinds.count("LOCAL_POSITION_NED") == 20
    hb = client.last("HEARTBEAT")
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4 and px4.mode_name(hb.custom_mode) == "POSCTL"
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    pos = client.last("LOCAL_POSITION_NED")
    assert pos.z < 0 and math.isclose(-pos.z, sim.airframe.state().position[2], abs_tol=1e-3)  # NED: up is -z
    yaw_enu = sim.airframe.state().yaw
    assert math.isclose(
        wrap_angle(client.last("ATTITUDE").yaw - enu_ned.yaw_enu_to_ned(yaw_enu)), 0, abs_tol=1e-4
    )


def test_offboard_refused_without_a_setpoint_stream(fc):
    _, client = fc
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(0.1)
    assert client.acks[MODE] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert any("OFFBOARD refused" in str(m.text) for m in client.messages if m.get_type() == "STATUSTEXT")


def test_offboard_accepted_after_a_stream_and_lost_when_it_stops(fc):
    sim, client = fc
    ground = sim.airframe.state().position.copy()
    client.step(1.0, each=lambda: position_setpoint(client, ground))
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(0.05, each=lambda: position_setpoint(client, ground))
    assert client.acks[MODE] == mavlink.MAV_RESULT_ACCEPTED
    client.command(ARM, 1)
    client.step(1.0, each=lambda: position_setpoint(client, [0.0, 0.0, 1.0]))
    assert client.acks[ARM] == mavlink.MAV_RESULT_ACCEPTED
    assert sim.mode == "OFFBOARD" and sim.armed
    client.step(3.0, each=lambda: position_setpoint(client, [0.0, 0.0, 1.0]))
    assert sim.airframe.state().position[2] > 0.5  # it took off on setpoints alone
    client.step(0.9)  # setpoints stop: not yet COM_OF_LOSS_T (1 s, PX4's default)
    assert sim.mode == "OFFBOARD"
    client.step(0.2)  # offboard loss after COM_OF_LOSS_T, PX4's default action lands
    assert sim.mode == "AUTO.LAND"
    assert any("offboard lost" in t for t in sim.texts)


@pytest.mark.parametrize(
    ("q", "thrust", "mask", "why"),
    [
        ([1.2, 0.0, 0.0, 0.0], 0.5, 0b111, "non-unit quaternion"),
        ([1.0, 0.0, 0.0, 0.0], 0.5, 0b011, "mixed body-rate mask"),
        ([1.0, 0.0, 0.0, 0.0], 1.5, 0b111, "thrust"),
        ([1.0, 0.0, 0.0, 0.0], 0.5, 0b111 | (1 << 7), "attitude and thrust"),
        ([math.nan, 0.0, 0.0, 0.0], 0.5, 0b111, "non-finite"),
    ],
)
def test_malformed_attitude_targets_are_rejected_and_are_no_proof_of_life(fc, q, thrust, mask, why):
    sim, client = fc
    client.step(1.0, each=lambda: attitude_setpoint(client, q, thrust, mask))
    assert len(sim.rejected) == 20 and why in sim.rejected[0]
    assert sim.counters.setpoints == 0
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(0.05)
    assert client.acks[MODE] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def test_malformed_position_targets_are_rejected(fc):
    sim, client = fc
    client.step(0.05, each=lambda: position_setpoint(client, [0, 0, 1], frame=mavlink.MAV_FRAME_BODY_NED))
    client.step(0.05, each=lambda: position_setpoint(client, [0, 0, 1], mask=POS_MASK | 0b001))
    assert len(sim.rejected) == 2 and "coordinate_frame" in sim.rejected[0] and "position" in sim.rejected[1]


def test_a_valid_attitude_target_is_converted_to_enu(fc):
    sim, client = fc
    q = enu_ned.attitude_quaternion_ned(0.1, -0.05, 0.7)
    client.step(0.05, each=lambda: attitude_setpoint(client, q, 0.25))
    roll, pitch, yaw, thrust = sim.setpoint.attitude
    assert np.allclose([roll, pitch, yaw], [0.1, -0.05, 0.7], atol=1e-6)
    assert math.isclose(thrust, 0.25 / 0.5 * 9.81, rel_tol=1e-6)


def test_commands_are_acknowledged(fc):
    sim, client = fc
    client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan)
    client.command(MODE, 0, 6, 0)  # without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    client.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500)
    client.step(0.05)
    assert client.acks[mavlink.MAV_CMD_NAV_TAKEOFF] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed
    assert client.acks[mavlink.MAV_CMD_DO_SET_SERVO] == mavlink.MAV_RESULT_UNSUPPORTED
    client.command(ARM, 1)
    client.step(0.05)
    assert client.acks[MODE] == mavlink.MAV_RESULT_DENIED
    assert client.acks[ARM] == mavlink.MAV_RESULT_ACCEPTED
    client.step(1.0)
    assert client.last("HEARTBEAT").base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    client.command(ARM, 0)
    client.step(0.05)
    assert client.acks[ARM] == mavlink.MAV_RESULT_ACCEPTED and not sim.armed


def test_frames_over_the_side_channel(fc):
    _, client = fc
    reply = client.channel.call("frame", 5.0)
    assert reply is not None
    from flie_bt.backends.mavlink.channel import decode_frame

    frame = decode_frame(*reply)
    assert frame.depth.shape == (40, 64) and frame.rgb.shape == (40, 64, 3)
    assert frame.intrinsics.width == 64 and np.allclose(frame.T_world_optical[3], [0, 0, 0, 1])
