"""Safety: heartbeat loss, camera stall and geofence breach make the vehicle hold and then land; pilot
takeover stops setpoints at once, each case against the loopback FC (the rules alone: test_safety.py)."""

import math

import numpy as np
import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.backends.mavlink.backend import MavlinkBackend, MavlinkParams, Phase
from flie_bt.backends.pybullet import CameraParams
from flie_bt.platform import FlightState
from flie_bt.safety import SafetyParams
from flie_bt.vehicle_sim.sim import VehicleSim

WORLD = "missions/worlds/single_structure.yaml"
FENCE = SafetyParams(geofence_min=(-2.0, -2.0, -0.5), geofence_max=(2.0, 2.0, 2.0))


@pytest.fixture
def flying():
    sim = VehicleSim(WORLD, camera=CameraParams(width=64, height=40)).start()
    params = MavlinkParams(connection=sim.mavlink_address, sim_channel=sim.channel_address, frame_timeout=0.5)
    backend = MavlinkBackend(params, safety=FENCE)
    backend.arm()
    backend.takeoff(1.0)
    end = backend.time() + 20.0
    while backend.flight_state is not FlightState.FLYING and backend.time() < end:
        backend.advance(0.05)
    assert backend.flight_state is FlightState.FLYING
    yield sim, backend
    backend.close()
    sim.stop()


def advance_until(backend, condition, limit, each=None):
    end = backend.time() + limit
    while not condition() and backend.time() < end - 1e-9:
        if each is not None:
            each()
        backend.advance(0.05)
    return condition()


def hold_then_land(sim, backend, kind):
    """The common sequence after a trigger: FAILED at once, SAFETY_HOLD for hold_time, then LANDING."""
    assert backend.flight_state is FlightState.FAILED and kind in backend.failure
    assert backend.phase is Phase.SAFETY_HOLD
    hold = backend.target.position.copy()
    trigger = backend.events[-1].time
    assert advance_until(backend, lambda: backend.phase is not Phase.SAFETY_HOLD, 3.0)
    assert backend.phase is Phase.LANDING
    assert math.isclose(backend.time() - trigger, 1.0, abs_tol=0.051)  # hold_time
    return hold


def test_heartbeat_loss_holds_then_lands(flying, caplog):
    caplog.set_level("WARNING", logger="flie_bt.mavlink")
    sim, backend = flying
    sim.cut_link()
    backend.advance(0.05)
    cut = backend.time()
    assert advance_until(backend, lambda: backend.flight_state is FlightState.FAILED, 3.0)
    assert backend.events[-1].kind == "heartbeat"
    assert 1.5 <= backend.time() - cut + 1.0 <= 2.6  # the last heartbeat came up to 1 s before the cut
    hold_then_land(sim, backend, "heartbeat")
    # the flight controller heard nothing either: its own offboard-loss failsafe lands it
    assert sim.mode == "AUTO.LAND"
    assert advance_until(backend, lambda: sim.airframe.flight_state is FlightState.DISARMED, 10.0)
    assert "safety (heartbeat)" in caplog.text  # logged


def test_camera_stall_holds_then_lands(flying, caplog):
    caplog.set_level("WARNING", logger="flie_bt.mavlink")
    sim, backend = flying
    assert backend.frame() is not None
    sim.stall_camera()
    backend.advance(0.05)
    start = backend.time()
    frames_asked = []
    assert advance_until(
        backend,
        lambda: backend.flight_state is FlightState.FAILED,
        3.0,
        each=lambda: frames_asked.append(backend.frame()),  # GatherFrame asks every tick while pending
    )
    assert all(f is None for f in frames_asked)
    assert backend.events[-1].kind == "camera"
    assert math.isclose(backend.time() - start, 1.0, abs_tol=0.11)
    hold = hold_then_land(sim, backend, "camera")
    assert np.allclose(sim.setpoint.position, hold)  # the last setpoints held the position
    assert advance_until(backend, lambda: sim.airframe.flight_state is FlightState.LANDED, 10.0)
    assert sim.mode == "AUTO.LAND"
    assert "safety (camera)" in caplog.text  # logged


def test_geofence_breach_holds_then_lands(flying, caplog):
    caplog.set_level("WARNING", logger="flie_bt.mavlink")
    sim, backend = flying
    sim.glitch_position((2.5, 0.0, 0.0))  # the estimate jumps outside the fence
    assert advance_until(backend, lambda: backend.flight_state is FlightState.FAILED, 1.0)
    assert backend.events[-1].kind == "geofence"
    hold_then_land(sim, backend, "geofence")
    assert advance_until(backend, lambda: sim.mode == "AUTO.LAND", 1.0)
    assert "safety (geofence)" in caplog.text  # logged


def test_pilot_takeover_stops_setpoints_at_once(flying, caplog):
    caplog.set_level("WARNING", logger="flie_bt.mavlink")
    sim, backend = flying
    sim.pilot_takeover("POSCTL")
    backend.advance(0.05)
    switched = backend.time()
    assert advance_until(backend, lambda: backend.flight_state is FlightState.FAILED, 2.0)
    detected = backend.time()
    assert detected - switched <= 1.05  # the next heartbeat (1 Hz) shows the mode
    assert backend.events[-1].kind == "takeover" and "POSCTL" in backend.failure
    assert backend.phase is Phase.STOPPED
    sent = dict(backend.link.sent)
    received = sim.counters.setpoints
    backend.advance(2.0)
    assert backend.link.sent.get("SET_POSITION_TARGET_LOCAL_NED") == sent.get("SET_POSITION_TARGET_LOCAL_NED")
    assert sim.counters.setpoints == received
    assert "COMMAND_LONG" not in sent or backend.link.sent["COMMAND_LONG"] == sent["COMMAND_LONG"]  # no land
    assert sim.mode == "POSCTL" and sim.airframe.flight_state is FlightState.FLYING  # the pilot has it
    backend.set_reference(backend.target)  # ignored after a failure, no error
    assert "safety (takeover)" in caplog.text  # logged


def test_closing_during_a_safety_hold_finishes_the_hold_then_lands(flying):
    """Under `flie-bt run` the tree stops on FAILED at once and the backend is closed: the hold and the
    landing still happen."""
    sim, backend = flying
    sim.stall_camera()
    backend.advance(0.05)
    assert advance_until(
        backend, lambda: backend.phase is Phase.SAFETY_HOLD, 3.0, each=lambda: backend.frame()
    )
    trigger = backend.time()
    backend.close()
    assert backend.phase is Phase.LANDING
    assert math.isclose(backend.time() - trigger, 1.0, abs_tol=0.051)
    from flie_bt.vehicle_sim.loopback import RawClient

    client = RawClient(sim)
    client.step(0.1)
    assert sim.mode == "AUTO.LAND"
    client.close()


def stalled_camera(ready_timeout):
    """A loopback vehicle whose camera sends nothing, and a backend connected to it."""
    sim = VehicleSim(WORLD, camera=CameraParams(width=64, height=40)).start()
    sim.stall_camera()
    params = MavlinkParams(connection=sim.mavlink_address, sim_channel=sim.channel_address, frame_timeout=0.1)
    return sim, MavlinkBackend(params, safety=SafetyParams(camera_ready_timeout=ready_timeout))


def test_arming_waits_for_the_camera_and_refuses_without_one():
    """Pre-arm: no setpoint and no motors until the first frame; none within camera_ready_timeout
    (backend and wall seconds) fails the vehicle on the ground."""
    sim, backend = stalled_camera(1.0)
    try:
        backend.arm()
        backend.takeoff(1.0)
        assert backend.phase is Phase.SENSORS
        assert advance_until(backend, lambda: backend.phase is not Phase.SENSORS, 30.0)
        assert backend.phase is Phase.IDLE and backend.flight_state is FlightState.FAILED
        assert "pre-arm: no camera frame" in backend.failure
        assert backend.events[-1].kind == "camera"
        assert not sim.armed and sim.mode == "POSCTL"  # never asked for OFFBOARD, never armed
    finally:
        backend.close()
        sim.stop()


def test_arming_goes_on_once_a_late_camera_streams():
    sim, backend = stalled_camera(5.0)
    try:
        backend.arm()
        backend.takeoff(1.0)
        advance_until(backend, lambda: False, 0.5)
        assert backend.phase is Phase.SENSORS and sim.mode != "OFFBOARD"  # still waiting, nothing sent
        sim.stall_camera(False)
        assert advance_until(backend, lambda: backend.flight_state is FlightState.FLYING, 20.0)
        assert backend.failure is None and "camera streaming" in " ".join(backend.log)
    finally:
        backend.close()
        sim.stop()
