"""MavlinkLink over UDP on 127.0.0.1 against a bare pymavlink peer: heartbeat, telemetry, command + ACK."""

import math

import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.backends.mavlink.link import MAV_COMP_ID_ONBOARD_COMPUTER, MavlinkLink, mavlink, mavutil


@pytest.fixture
def pair():
    fc = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
    port = fc.port.getsockname()[1]
    link = MavlinkLink(f"udpout:127.0.0.1:{port}", heartbeat_period=1.0)
    yield fc, link
    link.close()
    fc.close()


def receive(fc, kind, tries=100):
    for _ in range(tries):
        msg = fc.recv_match(type=kind, blocking=True, timeout=0.05)
        if msg is not None:
            return msg
    return None


def pump(link, now, condition, tries=100):
    import time

    for _ in range(tries):
        link.poll(now)
        if condition():
            return True
        time.sleep(0.005)
    return False


def test_companion_heartbeat_once_per_period(pair):
    fc, link = pair
    for now in (0.0, 0.3, 0.99, 1.0, 1.5, 2.0):
        link.tick(now)
    assert link.sent["HEARTBEAT"] == 3
    hb = receive(fc, "HEARTBEAT")
    assert hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER and hb.autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert hb.get_srcComponent() == MAV_COMP_ID_ONBOARD_COMPUTER


def test_flight_controller_status_and_telemetry(pair):
    fc, link = pair
    link.tick(0.0)
    assert receive(fc, "HEARTBEAT") is not None  # now the FC knows where we are
    assert math.isinf(link.heartbeat_age(0.0))
    armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | 1
    fc.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, armed, 6 << 16, 4)
    fc.mav.local_position_ned_send(100, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3)
    fc.mav.attitude_send(100, 0.1, 0.2, 0.3, 0, 0, 0)
    fc.mav.extended_sys_state_send(0, mavlink.MAV_LANDED_STATE_IN_AIR)
    assert pump(link, 5.0, lambda: link.fc.position is not None and link.fc.landed_state != 0)
    status = link.fc
    assert status.armed and status.custom_mode == 6 << 16 and status.system == 1
    assert status.position.z == pytest.approx(-3.0) and status.attitude.yaw == pytest.approx(0.3)
    assert link.heartbeat_age(6.5) == pytest.approx(1.5)


def test_command_and_ack(pair):
    fc, link = pair
    link.tick(0.0)
    assert receive(fc, "HEARTBEAT") is not None
    link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), 0.0)
    cmd = receive(fc, "COMMAND_LONG")
    assert cmd.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and cmd.param1 == 1.0 and cmd.param7 == 0.0
    assert link.ack(cmd.command) is None
    fc.mav.command_ack_send(cmd.command, mavlink.MAV_RESULT_ACCEPTED)
    assert pump(link, 0.1, lambda: link.ack(cmd.command) is not None)
    assert link.ack(cmd.command) == mavlink.MAV_RESULT_ACCEPTED
    link.command(cmd.command, (1.0,), 0.2)  # a new request forgets the old ACK
    assert link.ack(cmd.command) is None


def test_ground_station_heartbeats_are_not_the_flight_controller(pair):
    fc, link = pair
    link.tick(0.0)
    assert receive(fc, "HEARTBEAT") is not None
    fc.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    import time

    time.sleep(0.05)
    link.poll(1.0)
    assert link.fc.last_heartbeat is None
