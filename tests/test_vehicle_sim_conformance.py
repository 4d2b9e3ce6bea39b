"""What standard MAVLink clients need from the loopback flight controller, message by message (lock-step,
plain pymavlink): PX4's onboard stream rates, SET_MESSAGE_INTERVAL and MAV_CMD_REQUEST_MESSAGE, the
parameter protocol (PX4 bytewise, ArduPilot C-cast), PX4's NAV_TAKEOFF, velocity and position+velocity
setpoints, and PX4's offboard-entry rule (one setpoint younger than COM_OF_LOSS_T)."""

import math
import struct

import numpy as np
import pytest

pytest.importorskip("pymavlink")  # the `vehicle` extra

from flie_bt.backends.mavlink import enu_ned, px4
from flie_bt.backends.mavlink.link import mavlink
from flie_bt.backends.pybullet import CameraParams
from flie_bt.vehicle_sim.loopback import RawClient
from flie_bt.vehicle_sim.sim import VehicleSim

WORLD = "missions/worlds/single_structure.yaml"
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
MODE = px4.MAV_CMD_DO_SET_MODE
VEL_ONLY = 0b111 | (0b111 << 6) | (1 << 11)  # position and accelerations ignored, yaw used
POS_VEL = (0b111 << 6) | (1 << 11)  # position and velocity used


@pytest.fixture(params=["px4"])
def fc(request):
    sim = VehicleSim(WORLD, autopilot=request.param, camera=CameraParams(width=64, height=40)).start()
    client = RawClient(sim)
    yield sim, client
    client.close()
    sim.stop()


def of_type(client, kind):
    return [m for m in client.messages if m.get_type() == kind]


def target(client, mask, pos_enu=(0, 0, 0), vel_enu=(0, 0, 0), yaw_enu=0.0):
    x, y, z = enu_ned.enu_to_ned(pos_enu)
    vx, vy, vz = enu_ned.enu_to_ned(vel_enu)
    client.mav.mav.set_position_target_local_ned_send(
        0,
        1,
        1,
        mavlink.MAV_FRAME_LOCAL_NED,
        mask,
        x,
        y,
        z,
        vx,
        vy,
        vz,
        0,
        0,
        0,
        enu_ned.yaw_enu_to_ned(yaw_enu),
        0,
    )


def test_onboard_streams_at_px4_default_rates_capped_at_the_control_rate(fc):
    _, client = fc
    client.step(4.0)
    counts = {k: len(of_type(client, k)) for k in (
        "SYS_STATUS", "ATTITUDE_QUATERNION", "ALTITUDE", "BATTERY_STATUS", "HOME_POSITION",
        "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "GPS_RAW_INT",
    )}  # fmt: skip
    expected = {  # Hz x 4 s; ATTITUDE_QUATERNION (50 Hz) and GLOBAL_POSITION_INT (50 Hz) capped at 20 Hz
        "SYS_STATUS": 20, "ATTITUDE_QUATERNION": 80, "ALTITUDE": 40, "BATTERY_STATUS": 2, "HOME_POSITION": 2,
        "EXTENDED_SYS_STATE": 20, "GLOBAL_POSITION_INT": 80, "GPS_RAW_INT": 40,
    }  # fmt: skip
    assert all(abs(counts[k] - n) <= 1 for k, n in expected.items()), counts  # ±1: both ends of the window
    sys_status = of_type(client, "SYS_STATUS")[-1]
    for bit in ("3D_GYRO", "3D_ACCEL", "3D_MAG", "GPS"):
        flag = getattr(mavlink, f"MAV_SYS_STATUS_SENSOR_{bit}")
        assert sys_status.onboard_control_sensors_present & sys_status.onboard_control_sensors_health & flag
    assert sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert 14000 < sys_status.voltage_battery < 16900 and sys_status.battery_remaining > 95
    q = of_type(client, "ATTITUDE_QUATERNION")[-1]
    assert math.isclose(math.hypot(q.q1, q.q2, q.q3, q.q4), 1.0, abs_tol=1e-6)
    home = of_type(client, "HOME_POSITION")[-1]
    assert home.latitude == pytest.approx(473977420, abs=200) and home.z == pytest.approx(-0.0, abs=0.3)


def test_message_interval_and_request_message(fc):
    _, client = fc
    sys_status = mavlink.MAVLINK_MSG_ID_SYS_STATUS
    client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, sys_status, 1e6)  # 1 Hz
    client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)  # off
    client.step(0.05)
    assert client.acks[mavlink.MAV_CMD_SET_MESSAGE_INTERVAL] == mavlink.MAV_RESULT_ACCEPTED
    client.messages.clear()
    client.step(3.0)
    assert len(of_type(client, "SYS_STATUS")) == 3 and not of_type(client, "ATTITUDE")
    client.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, sys_status)
    client.step(0.05)
    assert of_type(client, "MESSAGE_INTERVAL")[-1].interval_us == 1_000_000
    client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    client.step(0.05)
    assert client.acks[mavlink.MAV_CMD_REQUEST_MESSAGE] == mavlink.MAV_RESULT_ACCEPTED
    version = of_type(client, "AUTOPILOT_VERSION")[-1]
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 9999)  # no such stream here
    client.step(0.05)
    assert client.acks[mavlink.MAV_CMD_REQUEST_MESSAGE] == mavlink.MAV_RESULT_DENIED


@pytest.mark.parametrize("fc", ["px4", "ardupilot"], indirect=True)
def test_parameter_protocol(fc):
    sim, client = fc
    client.mav.mav.param_request_list_send(1, 1)
    client.step(0.05)
    values = {str(m.param_id): m for m in of_type(client, "PARAM_VALUE")}
    assert len(values) == len(sim.param_table.params) == values[next(iter(values))].param_count
    assert sorted(m.param_index for m in values.values()) == list(range(len(values)))
    int_name, wire_int = ("MAV_SYS_ID", True) if sim.autopilot == "px4" else ("SYSID_THISMAV", False)
    raw = values[int_name].param_value
    assert (struct.unpack("<i", struct.pack("<f", raw))[0] if wire_int else raw) == 1  # bytewise / C-cast
    name = "COM_OF_LOSS_T" if sim.autopilot == "px4" else "MOT_THST_HOVER"
    client.mav.mav.param_set_send(1, 1, name.encode(), 0.35, mavlink.MAV_PARAM_TYPE_REAL32)
    client.step(0.05)
    echo = of_type(client, "PARAM_VALUE")[-1]
    assert str(echo.param_id) == name and echo.param_value == pytest.approx(0.35)
    client.messages.clear()
    client.mav.mav.param_request_read_send(1, 1, name.encode(), -1)
    client.mav.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)  # no answer, as the firmwares do
    client.step(0.05)
    assert [m.param_value for m in of_type(client, "PARAM_VALUE")] == [pytest.approx(0.35)]
    if sim.autopilot == "px4":
        assert sim.offboard_loss_timeout == pytest.approx(0.35)  # the rule reads the parameter
    else:
        assert sim.hover_thrust == pytest.approx(0.35)


def test_offboard_entry_needs_one_recent_setpoint_not_a_long_stream(fc):
    sim, client = fc
    target(client, VEL_ONLY)
    client.step(0.05)
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(0.05)
    assert client.acks[MODE] == mavlink.MAV_RESULT_ACCEPTED and sim.mode == "OFFBOARD"
    client.command(MODE, *px4.set_mode_params("POSCTL"))
    client.step(1.2)  # the last setpoint is now older than COM_OF_LOSS_T
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(0.05)
    assert client.acks[MODE] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def test_px4_takeoff_climbs_to_mis_takeoff_alt_then_loiters(fc):
    sim, client = fc
    client.command(ARM, 1)
    client.step(0.1)
    client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    client.step(0.1)
    assert (
        client.acks[mavlink.MAV_CMD_NAV_TAKEOFF] == mavlink.MAV_RESULT_ACCEPTED and sim.mode == "AUTO.TAKEOFF"
    )
    client.step(8.0)
    assert sim.mode == "AUTO.LOITER"
    ground = sim.airframe.ground_z
    assert sim.airframe.state().position[2] - ground == pytest.approx(2.5, abs=0.2)  # MIS_TAKEOFF_ALT


def test_velocity_and_position_velocity_setpoints_fly_and_are_no_offboard_loss(fc):
    sim, client = fc
    client.command(ARM, 1)
    client.step(0.1)
    client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    client.step(6.0)
    start = sim.airframe.state().position.copy()
    client.step(0.1, each=lambda: target(client, VEL_ONLY, vel_enu=(0.5, 0, 0)))
    client.command(MODE, *px4.set_mode_params("OFFBOARD"))
    client.step(4.0, each=lambda: target(client, VEL_ONLY, vel_enu=(0.5, 0, 0)))
    moved = sim.airframe.state().position - start
    assert sim.mode == "OFFBOARD" and not sim.rejected
    assert 1.2 < moved[0] < 2.2 and abs(moved[1]) < 0.2 and abs(moved[2]) < 0.2  # ~0.5 m/s east
    goal = start + np.array([0.0, 1.0, 0.0])
    client.step(6.0, each=lambda: target(client, POS_VEL, pos_enu=goal, vel_enu=(0, 0, 0)))
    assert sim.mode == "OFFBOARD" and not sim.rejected
    assert sim.airframe.state().position == pytest.approx(goal, abs=0.25)
    client.step(0.05, each=lambda: target(client, VEL_ONLY & ~0b001))  # mixed position mask
    assert "mixed" in sim.rejected[-1]
