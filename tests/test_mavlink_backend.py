"""MavlinkBackend against the loopback flight controller (127.0.0.1, lock-step): position and attitude
control, the arming sequence, state and frame conversions, refusals."""

import math

import numpy as np
import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.backends.mavlink.backend import MavlinkBackend, MavlinkParams, Phase
from flie_bt.backends.pybullet import CameraParams
from flie_bt.perception.camera import optical_pose, rotation_rpy
from flie_bt.platform import Backend, BackendError, FlightState, Reference
from flie_bt.safety import SafetyParams
from flie_bt.vehicle_sim.sim import FcParams, VehicleSim

WORLD = "missions/worlds/single_structure.yaml"


@pytest.fixture
def sim():
    vehicle = VehicleSim(WORLD, camera=CameraParams(width=64, height=40)).start()
    yield vehicle
    vehicle.stop()


def connect(sim, **changes):
    safety = changes.pop("safety", SafetyParams())
    params = MavlinkParams(connection=sim.mavlink_address, sim_channel=sim.channel_address, **changes)
    return MavlinkBackend(params, safety=safety)


def run_until(backend, condition, limit=30.0):
    end = backend.time() + limit
    while not condition() and backend.time() < end:
        backend.advance(0.05)
    return condition()


def take_off(backend, altitude=1.0):
    backend.arm()
    backend.takeoff(altitude)
    assert run_until(backend, lambda: backend.state().flight_state is FlightState.FLYING)


@pytest.mark.parametrize("control", ["position", "attitude"])
def test_take_off_fly_to_a_reference_and_land(sim, control):
    fly_a_reference(sim, control, "px4")


@pytest.mark.parametrize("control", ["position", "attitude"])
def test_ardupilot_guided_and_guided_nogps(control):
    vehicle = VehicleSim(WORLD, camera=CameraParams(width=32, height=20), autopilot="ardupilot").start()
    try:
        fly_a_reference(vehicle, control, "ardupilot")
        assert vehicle.counters.modes[0][1] == ("GUIDED" if control == "position" else "GUIDED_NOGPS")
        assert vehicle.mode == "LAND"
        takeoffs = vehicle.counters.commands.get(22, 0)  # MAV_CMD_NAV_TAKEOFF
        assert takeoffs == (1 if control == "position" else 0)
    finally:
        vehicle.stop()


def fly_a_reference(sim, control, autopilot):
    with connect(sim, control=control, autopilot=autopilot) as backend:
        assert isinstance(backend, Backend)
        assert backend.state().flight_state is FlightState.DISARMED
        backend.arm()
        backend.takeoff(1.0)
        seen = []
        assert run_until(
            backend, lambda: seen.append(backend.phase) or backend.flight_state is FlightState.FLYING
        )
        phases = [p for i, p in enumerate(seen) if i == 0 or seen[i - 1] != p]
        if autopilot == "px4":
            assert phases == [Phase.SENSORS, Phase.PRESTREAM, Phase.MODE, Phase.ARM, Phase.ACTIVE]
            # OFFBOARD was asked for only after more than a second of setpoints
            first_mode_change = sim.counters.modes[0]
            assert first_mode_change[1] == "OFFBOARD" and first_mode_change[0] >= 1.2 - 1e-9
        else:
            takeoff = [Phase.TAKEOFF_CMD] if control == "position" else []
            assert phases == [Phase.SENSORS, Phase.MODE, Phase.ARM, *takeoff, Phase.ACTIVE]
        backend.set_reference(Reference(np.array([0.5, 0.3, 1.2]), 1.0))
        backend.advance(6.0)
        state = backend.state()
        assert np.allclose(state.position, [0.5, 0.3, 1.2], atol=0.05)
        assert abs(math.remainder(state.yaw - 1.0, 2 * math.pi)) < 0.05
        truth = sim.airframe.state()
        assert np.allclose(state.position, truth.position, atol=1e-3)  # NED round trip
        assert abs(math.remainder(state.yaw - truth.yaw, 2 * math.pi)) < 1e-3
        backend.land()
        assert run_until(backend, lambda: backend.flight_state in (FlightState.LANDED, FlightState.DISARMED))
        assert run_until(backend, lambda: backend.flight_state is FlightState.DISARMED, limit=5.0)
        assert sim.rejected == []
        assert sim.setpoint.kind == control
        sent = backend.link.sent
        kind = "SET_POSITION_TARGET_LOCAL_NED" if control == "position" else "SET_ATTITUDE_TARGET"
        assert sent[kind] == sim.counters.setpoints
        assert sim.counters.companion_heartbeats >= int(backend.time()) - 1  # 1 Hz


def test_attitude_mode_thrust_is_normalised_by_the_hover_thrust():
    sim = VehicleSim(WORLD, camera=CameraParams(width=64, height=40), fc=FcParams(hover_thrust=0.4)).start()
    try:
        with connect(sim, control="attitude", hover_thrust=0.4) as backend:
            take_off(backend)
            backend.advance(3.0)
            assert abs(sim.setpoint.thrust - 0.4) < 0.03  # hovering: the normalised hover thrust
            assert abs(sim.setpoint.attitude[3] - 9.81) < 0.6
            assert abs(backend.state().position[2] - 1.0) < 0.05
    finally:
        sim.stop()


def test_frames_come_from_the_simulated_camera_at_the_current_pose(sim):
    with connect(sim) as backend:
        take_off(backend)
        frame = backend.frame()
        assert frame is not None and frame.depth.shape == (40, 64)
        assert frame.stamp == backend.time()
        s = sim.airframe.state()
        expected = optical_pose(s.position, rotation_rpy(s.roll, s.pitch, s.yaw), np.array([0.12, 0.0, 0.0]))
        assert np.allclose(frame.T_world_optical, expected, atol=1e-6)


FENCE = SafetyParams(geofence_min=(-3.0, -3.0, -0.5), geofence_max=(3.0, 3.0, 2.5))


def test_refusals(sim):
    with connect(sim, safety=FENCE) as backend:
        with pytest.raises(BackendError, match="not armed"):
            backend.takeoff(1.0)
        with pytest.raises(BackendError, match="take off first"):
            backend.set_reference(Reference(np.zeros(3), 0.0))
        take_off(backend)
        with pytest.raises(BackendError, match="finite"):
            backend.set_reference(Reference(np.array([math.nan, 0.0, 1.0]), 0.0))
        with pytest.raises(BackendError, match="duration"):
            backend.advance(-1.0)
        assert backend.events == [] and backend.flight_state is FlightState.FLYING


def test_a_reference_outside_the_fence_is_a_safety_event_that_holds_and_lands(sim):
    with connect(sim, safety=FENCE) as backend:
        take_off(backend)
        with pytest.raises(BackendError, match=r"reference \[5.0, 0.0, 1.0\] is outside the fence"):
            backend.set_reference(Reference(np.array([5.0, 0.0, 1.0]), 0.0))
        (event,) = backend.events
        assert (event.kind, event.message) == ("geofence", "reference [5.0, 0.0, 1.0] is outside the fence")
        backend.advance(0.05)
        assert backend.flight_state is FlightState.FAILED and backend.phase is Phase.SAFETY_HOLD
        assert run_until(backend, lambda: backend.phase is Phase.LANDING, 3.0)


def test_a_take_off_above_the_fence_is_a_safety_event_that_abandons_the_arming(sim):
    with connect(sim, safety=FENCE) as backend:
        backend.arm()
        with pytest.raises(BackendError, match="outside the fence"):
            backend.takeoff(3.0)
        assert [e.kind for e in backend.events] == ["geofence"]
        backend.advance(0.05)
        assert backend.flight_state is FlightState.FAILED and backend.phase is Phase.IDLE


def test_vision_pose_is_forwarded_in_ned(sim):
    with connect(sim) as backend:
        backend.forward_vision(np.array([1.0, 2.0, 0.5]), yaw=0.0)
        backend.advance(0.1)
        msg = sim.last_vision
        assert msg is not None and sim.counters.vision == 1
        assert np.allclose([msg.x, msg.y, msg.z], [2.0, 1.0, -0.5])
        assert math.isclose(msg.yaw, math.pi / 2, rel_tol=1e-6)  # float32 on the wire


def test_no_flight_controller_is_an_error():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    params = MavlinkParams(connection=f"udpout:127.0.0.1:{port}", connect_timeout=0.3)
    with pytest.raises(BackendError, match="no heartbeat"):
        MavlinkBackend(params)


def test_close_while_airborne_commands_a_landing(sim):
    backend = connect(sim)
    take_off(backend)
    backend.close()
    backend.close()  # twice is fine
    from flie_bt.vehicle_sim.loopback import RawClient

    client = RawClient(sim)
    client.step(0.1)
    assert sim.mode == "AUTO.LAND"
    client.close()


def test_free_running_simulator_on_the_wall_clock():
    """The real-vehicle code path: no lock-step, time is the wall clock, the simulator paces itself."""
    vehicle = VehicleSim(WORLD, camera=CameraParams(width=64, height=40), lockstep=False).start()
    try:
        with connect(vehicle, lockstep=False) as backend:
            assert not backend.clock.lockstep
            start = backend.time()
            backend.advance(0.5)
            assert 0.5 <= backend.time() - start < 1.5  # wall seconds (generous: a shared machine)
            take_off(backend, altitude=0.6)
            assert abs(backend.state().position[2] - 0.6) < 0.15
            assert vehicle.rejected == [] and vehicle.mode == "OFFBOARD"
    finally:
        vehicle.stop()


def test_pose_from_odometry_alone():
    """A flight controller that streams ODOMETRY (LOCAL_NED pose, BODY_FRD velocity) and no
    LOCAL_POSITION_NED/ATTITUDE."""
    fc = FcParams(local_position=False, odometry=True)
    vehicle = VehicleSim(WORLD, camera=CameraParams(width=32, height=20), fc=fc).start()
    try:
        with connect(vehicle, control="attitude") as backend:
            take_off(backend)
            backend.set_reference(Reference(np.array([0.4, -0.3, 1.1]), -0.5))
            backend.advance(1.0)  # moving: the body-frame velocity has to be rotated
            state, truth = backend.state(), vehicle.airframe.measure()
            assert np.linalg.norm(truth.velocity) > 0.05
            assert np.allclose(state.velocity, truth.velocity, atol=0.02)
            backend.advance(5.0)
            state = backend.state()
            assert backend.link.fc.position is None and backend.link.fc.odometry is not None
            assert np.allclose(state.position, [0.4, -0.3, 1.1], atol=0.05)
            assert abs(math.remainder(state.yaw + 0.5, 2 * math.pi)) < 0.05
    finally:
        vehicle.stop()
