"""MavlinkBackend: the Backend protocol on a MAVLink flight controller (PX4 or ArduPilot).

Two control modes, chosen in the mission:

* ``position``: SET_POSITION_TARGET_LOCAL_NED (position + yaw, MAV_FRAME_LOCAL_NED) every control
  period; the flight controller's own position loop flies it.
* ``attitude``: the project's NMPC runs here, on the companion, in the PyBullet backend's position loop
  (:mod:`flie_bt.control.position_loop`: reference governor, NMPC, yaw loop, hover-thrust estimator) and sends
  SET_ATTITUDE_TARGET: the quaternion of (φ, θ, ψ_sp), ψ_sp = the measured yaw plus ψ̇ integrated over
  ``yaw_lead`` (the FC's yaw time constant, so that its P loop turns at ψ̇), body rates ignored, thrust
  (T + the hover-thrust estimator's bias) / g · ``hover_thrust`` clipped to [0, 1].

Start-up follows the autopilot's rules (:mod:`.px4`, :mod:`.ardupilot`): ``arm()`` first waits for the
camera's first frame (a pre-arm check: it never takes off blind; ``safety.camera_ready_timeout`` of both
backend and wall time, so that in lock-step a slow stream start-up is not outrun), then starts streaming
setpoints that hold the vehicle where it is, after ``prestream_time`` asks for OFFBOARD (GUIDED), then
arms, each step confirmed by COMMAND_ACK *and* the next HEARTBEAT; ``takeoff()`` sets the climb target
(it may be called while that is still going on). ``land()`` sends MAV_CMD_NAV_LAND; the vehicle is LANDED
when EXTENDED_SYS_STATE says on ground, DISARMED once the flight controller disarms.

Every call is non-blocking; :meth:`MavlinkBackend.advance` lets time pass in control periods, reading
telemetry, running the link's safety rules (:meth:`flie_bt.safety.SafetyMonitor.for_link`: heartbeat,
camera stall, geofence; one that fires holds, then lands: :class:`flie_bt.safety.HoldThenLand`) and
sending one setpoint per period. Time is the wall clock on a real vehicle, or the loopback simulator's
clock in lock-step (:mod:`.clock`).
"""

from __future__ import annotations

import enum
import logging
import math
import time as wall_time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.backends.mavlink import enu_ned
from flie_bt.backends.mavlink.ardupilot import ArduPilot
from flie_bt.backends.mavlink.camera import CameraSource, SimCamera
from flie_bt.backends.mavlink.channel import ChannelClient
from flie_bt.backends.mavlink.clock import LockstepClock, WallClock
from flie_bt.backends.mavlink.link import MavlinkLink, mavlink
from flie_bt.backends.mavlink.px4 import MAV_CMD_DO_SET_MODE, Px4
from flie_bt.control.nmpc import Nmpc, NmpcParams, NmpcResult, YawController
from flie_bt.control.position_loop import PositionLoop, PositionLoopParams
from flie_bt.platform import BackendError, FlightState, Reference, SensorFrame, VehicleState
from flie_bt.safety.rules import Facts, SafetyEvent, SafetyMonitor, SafetyParams
from flie_bt.safety.stop import HoldThenLand

LOG = logging.getLogger("flie_bt.mavlink")
GRAVITY = 9.81
# type masks: position + yaw used (velocity, acceleration, yaw rate ignored); attitude + thrust, rates ignored
POSITION_YAW_MASK = (0b111 << 3) | (0b111 << 6) | (1 << 11)
ATTITUDE_MASK = 0b111


@dataclass(frozen=True)
class MavlinkParams:
    """The ``backend:`` keys of a MAVLink mission (see docs/vehicle.md)."""

    connection: str = "udpout:127.0.0.1:14540"  # pymavlink connection string
    autopilot: str = "px4"  # px4 | ardupilot
    control: str = "position"  # position | attitude
    source_system: int = 1
    source_component: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    baud: int = 921600  # serial connections only
    control_rate: float = 20.0  # Hz: setpoints (and NMPC solves) per second
    hover_thrust: float = 0.5  # attitude: normalised thrust that hovers (PX4 MPC_THR_HOVER)
    ground_z: float = 0.0  # m: take-off altitudes are above this height (world ENU)
    max_speed: float = 0.6  # m/s, attitude mode's reference governor
    takeoff_tolerance: float = 0.1  # m: TAKING_OFF -> FLYING
    yaw_gain: float = 1.5  # 1/s
    yaw_max_rate: float = 0.8  # rad/s
    hover_gain: float = 1.5  # attitude: hover-thrust estimator, m/s² of T per m·s of altitude error
    hover_bias_max: float = 2.0  # m/s², its bound (the NMPC has no integral action)
    yaw_lead: float = 0.36  # s: attitude mode, ψ_sp = ψ + ψ̇ · yaw_lead (1 / PX4 MC_YAW_P, default 2.8)
    solver: str = "rti"  # NMPC solver (attitude mode)
    camera_source: str = "auto"  # auto (sim with sim_channel, else realsense) | sim | realsense | ros2 | none
    pose_source: str = "fc"  # fc: the flight controller's own estimate | ros2: mocap/VIO forwarded to it
    sim_channel: str = ""  # tcp:HOST:PORT of the loopback simulator's side channel ("" on a vehicle)
    lockstep: bool = True  # with sim_channel: run on the simulator's clock
    connect_timeout: float = 10.0  # wall s to wait for the first heartbeat
    command_timeout: float = 1.0  # s before a command without ACK (or without effect) is sent again
    command_retries: int = 3
    frame_timeout: float = 2.0  # wall s to wait for a simulated frame


class Phase(enum.Enum):
    """Where the backend is in its own sequence (finer than FlightState)."""

    IDLE = "idle"  # disarmed, no setpoints
    SENSORS = "sensors"  # pre-arm: waiting for the camera's first frame
    PRESTREAM = "prestream"  # streaming hold setpoints before asking for the offboard mode
    MODE = "mode"  # waiting for OFFBOARD / GUIDED
    ARM = "arm"  # waiting for the motors
    TAKEOFF_CMD = "takeoff_cmd"  # ArduPilot GUIDED: waiting for MAV_CMD_NAV_TAKEOFF
    ACTIVE = "active"  # flying on setpoints
    SAFETY_HOLD = "safety_hold"  # a safety rule fired: holding before landing
    LANDING = "landing"  # MAV_CMD_NAV_LAND sent; no setpoints
    STOPPED = "stopped"  # no setpoints ever again (pilot took over, flight controller failed)


STREAMING = (Phase.PRESTREAM, Phase.MODE, Phase.ARM, Phase.TAKEOFF_CMD, Phase.ACTIVE, Phase.SAFETY_HOLD)


class MavlinkBackend:
    """A flight controller over MAVLink plus a camera source (implements ``Backend``)."""

    def __init__(
        self,
        params: MavlinkParams = MavlinkParams(),
        *,
        safety: SafetyParams = SafetyParams(),  # noqa: B008
        nmpc: NmpcParams | None = None,
        camera: CameraSource | None = None,
        link: MavlinkLink | None = None,
    ) -> None:
        if params.control not in ("position", "attitude"):
            raise BackendError(f"control must be 'position' or 'attitude', got {params.control!r}")
        if params.autopilot not in ("px4", "ardupilot"):
            raise BackendError(f"autopilot must be 'px4' or 'ardupilot', got {params.autopilot!r}")
        self.params = params
        self.autopilot = Px4() if params.autopilot == "px4" else ArduPilot()
        self.period = 1.0 / params.control_rate
        self.safety = SafetyMonitor.for_link(safety, LOG)
        self._stop = HoldThenLand(safety.hold_time)  # after a link rule: hold, then MAV_CMD_NAV_LAND
        self.channel: ChannelClient | None = None
        self.camera: CameraSource | None = None
        self.vision: Any = None  # an external pose source (``latest() -> VehicleState | None``, ``close()``)
        self._vision_stamp: float | None = None
        self.link: MavlinkLink | None = None
        self.failure: str | None = None
        self.log: list[str] = []
        self._closed = False
        try:
            if params.sim_channel:
                self.channel = ChannelClient(params.sim_channel, connect_timeout=params.connect_timeout)
                hello = self.channel.call("hello", params.connect_timeout)
                if hello is None:
                    raise BackendError(f"no answer from the simulator at {params.sim_channel}")
                lockstep = params.lockstep and bool(hello[0].get("lockstep"))
                self.clock = LockstepClock(self.channel, float(hello[0]["time"])) if lockstep else WallClock()
            else:
                self.clock = WallClock()
            source = params.camera_source
            if source == "auto":
                source = "sim" if self.channel is not None else ("none" if camera is None else "given")
            if camera is not None:
                self.camera = camera
            elif source == "sim":
                if self.channel is None:
                    raise BackendError("camera_source 'sim' needs sim_channel")
                self.camera = SimCamera(self.channel, params.frame_timeout)
            elif source == "realsense":
                raise BackendError("camera_source 'realsense': build the backend with make_backend()")
            self.link = link or MavlinkLink(
                params.connection,
                source_system=params.source_system,
                source_component=params.source_component,
                baud=params.baud,
            )
            self.loop = PositionLoop(
                Nmpc(nmpc or NmpcParams(dt=self.period), solver=params.solver),
                YawController(params.yaw_gain, params.yaw_max_rate),
                PositionLoopParams(
                    params.control_rate, params.max_speed, params.hover_gain, params.hover_bias_max
                ),
            )
            self.last_nmpc: NmpcResult | None = None
            self._phase = Phase.IDLE
            self._phase_since = self.clock.now()
            self._flight_state = FlightState.DISARMED
            self._target: Reference | None = None
            self._takeoff_target: Reference | None = None
            self._hold: Reference | None = None
            self._yaw_sp = 0.0
            self._sensors_wall_since = wall_time.monotonic()  # wall time arming began waiting for the camera
            self._sent_at: float | None = None
            self._tries = 0
            self._expected_mode: str | None = None
            self._last_state: VehicleState | None = None
            self._requested = 0.0  # backend time asked for through advance()
            self._next_control = self.clock.now()
            self._wait_for_flight_controller()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ Backend protocol
    def arm(self) -> None:
        """Start the arming sequence (stream, offboard mode, arm); returns at once."""
        if self._flight_state is FlightState.FAILED:
            raise BackendError(f"cannot arm: {self.failure}")
        if self._phase is Phase.IDLE:
            state = self.state()
            self._hold = Reference(state.position.copy(), state.yaw)
            self.loop.idle(state.position)
            self._yaw_sp = state.yaw
            self._sensors_wall_since = wall_time.monotonic()
            self._enter(Phase.SENSORS if self.camera is not None else self._first_arming_phase())
            self._note(f"arming: {self._phase.value}")

    def takeoff(self, altitude: float) -> None:
        """Climb to ``altitude`` above ``ground_z`` holding x, y and yaw (after arming completes)."""
        if self._flight_state is FlightState.FAILED:
            raise BackendError(f"cannot take off: {self.failure}")
        if self._phase is Phase.IDLE:
            raise BackendError("cannot take off: the vehicle is not armed (call arm() first)")
        if not (math.isfinite(altitude) and altitude > 0):
            raise BackendError(f"take-off altitude must be > 0 m, got {altitude}")
        state = self.state()
        target = np.array([state.position[0], state.position[1], self.params.ground_z + altitude])
        self.safety.check_reference(Reference(target, state.yaw), self.time())  # a refusal is an event
        self._takeoff_target = self._target = Reference(target, state.yaw)
        if self._phase is Phase.ACTIVE and self._flight_state is FlightState.LANDED:
            self._flight_state = FlightState.TAKING_OFF

    def land(self) -> None:
        """Land where the vehicle is (MAV_CMD_NAV_LAND); returns at once."""
        if self._phase in (Phase.ACTIVE, Phase.SAFETY_HOLD):
            self._send_land()
        elif self._phase in (Phase.PRESTREAM, Phase.MODE, Phase.ARM, Phase.TAKEOFF_CMD):
            self._note("land() before take-off: arming sequence abandoned")
            self._enter(Phase.IDLE)

    def state(self) -> VehicleState:
        """The latest pose and velocity in world ENU: from ODOMETRY (MAV_FRAME_LOCAL_NED, body-frame or
        local velocity) when that is the newest, else from LOCAL_POSITION_NED + ATTITUDE."""
        fc = self.link.fc if self.link is not None else None
        now = self.time()
        position, velocity = np.zeros(3), np.zeros(3)
        roll = pitch = yaw = 0.0
        odometry_first = (
            fc is not None
            and fc.odometry is not None
            and (fc.position_time is None or fc.odometry_time >= fc.position_time)
        )
        if odometry_first:
            o = fc.odometry
            position = enu_ned.ned_to_enu([o.x, o.y, o.z])
            roll, pitch, yaw = enu_ned.attitude_from_quaternion_ned(o.q)
            v = np.array([o.vx, o.vy, o.vz], dtype=float)
            if o.child_frame_id == mavlink.MAV_FRAME_BODY_FRD:  # PX4: velocity in the body frame
                v = enu_ned.rotation_from_quaternion(o.q) @ v
            velocity = enu_ned.ned_to_enu(v)
        elif fc is not None and fc.position is not None:
            m = fc.position
            position = enu_ned.ned_to_enu([m.x, m.y, m.z])
            velocity = enu_ned.ned_to_enu([m.vx, m.vy, m.vz])
        if not odometry_first and fc is not None and fc.attitude is not None:
            a = fc.attitude
            roll, pitch, yaw = enu_ned.euler_ned_to_enu(a.roll, a.pitch, a.yaw)
        return VehicleState(
            position, yaw, now, velocity, roll, pitch, self._flight_state, self.loop.failing_since
        )

    def frame(self) -> SensorFrame | None:
        """The latest camera frame (None without a camera, or while none has come)."""
        if self.camera is None:
            return None
        return self.camera.frame(self.time())

    def set_reference(self, reference: Reference) -> None:
        """Fly to ``reference``; ignored after a failure; refused while landing, and outside the geofence
        (a ``geofence`` SafetyEvent, which ends the flight: hold, then land)."""
        if self._flight_state is FlightState.FAILED:
            return
        if (
            self._flight_state in (FlightState.DISARMED, FlightState.LANDED)
            or self._phase is not Phase.ACTIVE
        ):
            raise BackendError(f"cannot fly to a reference while {self._flight_state.value}: take off first")
        if self._flight_state is FlightState.LANDING:
            raise BackendError("cannot fly to a reference while landing")
        position = np.asarray(reference.position, dtype=float).reshape(3)
        if not (np.all(np.isfinite(position)) and math.isfinite(reference.yaw)):
            raise BackendError(f"reference must be finite, got {position.tolist()}, yaw {reference.yaw}")
        self.safety.check_reference(Reference(position, reference.yaw), self.time())  # as the runner's
        self._target = Reference(position.copy(), wrap_angle(reference.yaw))
        if self._flight_state is FlightState.TAKING_OFF:
            self._flight_state = FlightState.FLYING

    def time(self) -> float:
        """Backend seconds: the wall clock, or the simulator's in lock-step."""
        return self.clock.now()

    def advance(self, duration: float) -> None:
        """Let ``duration`` pass, one control period at a time (telemetry, safety, one setpoint each)."""
        if duration < 0 or not math.isfinite(duration):
            raise BackendError(f"advance() needs a finite duration >= 0, got {duration}")
        if self._closed:
            raise BackendError("the backend is closed")
        self._requested = max(self._requested, self.time()) + duration
        # a control step at the start of each period (as the simulation does): the reference a tick
        # has just set is flown at once
        while self._next_control < self._requested - 1e-9:
            self.clock.wait_until(self._next_control, self._pump)
            self._control_step()
            self._next_control += self.period
        self.clock.wait_until(self._requested, self._pump)

    def close(self) -> None:
        """Stop; a vehicle still in the air is told to land first. Safe to call twice.

        A safety hold still running (the mission ended on FAILED at once) is flown to its end first —
        at most ``hold_time`` more — so that hold-then-land also happens under ``flie-bt run``.
        """
        if self._closed:
            return
        try:
            if getattr(self, "_phase", None) is Phase.SAFETY_HOLD and self.link is not None:
                end = self.time() + self._stop.hold_time + 2 * self.period
                while self._phase is Phase.SAFETY_HOLD and self.time() < end:
                    self.advance(self.period)
        except Exception:
            pass
        self._closed = True
        try:
            phase = getattr(self, "_phase", Phase.IDLE)
            if self.link is not None and phase in STREAMING and self._airborne():
                self._note("closing while airborne: landing")
                self.link.command(mavlink.MAV_CMD_NAV_LAND, (), self.time())
        except Exception:
            pass
        for part in (self.camera, self.vision, self.link, self.channel):
            try:
                if part is not None:
                    part.close()
            except Exception:
                pass

    def __enter__(self) -> MavlinkBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ extras
    @property
    def phase(self) -> Phase:
        """The backend's own sequence state."""
        return self._phase

    @property
    def flight_state(self) -> FlightState:
        """The current flight state."""
        return self._flight_state

    @property
    def target(self) -> Reference | None:
        """The reference being flown to."""
        return self._target

    @property
    def events(self) -> list[SafetyEvent]:
        """Safety events so far."""
        return self.safety.events

    def forward_vision(self, position: np.ndarray, yaw: float, roll: float = 0.0, pitch: float = 0.0) -> None:
        """Forward a motion-capture pose (world ENU) to the flight controller as VISION_POSITION_ESTIMATE."""
        if self.link is None:
            return
        x, y, z = enu_ned.enu_to_ned(position)
        r, p, w = enu_ned.euler_enu_to_ned(roll, pitch, yaw)
        self.link.mav.vision_position_estimate_send(int(self.time() * 1e6), x, y, z, r, p, w)
        self.link.count("VISION_POSITION_ESTIMATE")

    # ------------------------------------------------------------------ internals
    def _note(self, text: str) -> None:
        line = f"t={self.time():.2f} {text}"
        self.log.append(line)
        LOG.info(line)

    def _enter(self, phase: Phase) -> None:
        self._phase = phase
        self._phase_since = self.time()
        self._sent_at = None
        self._tries = 0

    def _first_arming_phase(self) -> Phase:
        return Phase.PRESTREAM if self.autopilot.prestream_time > 0 else Phase.MODE

    def _await_camera(self, now: float) -> None:
        """Pre-arm: go on with the first camera frame; fail (stay disarmed) after the timeout."""
        assert self.camera is not None
        if self.camera.frame(now) is not None:
            self._note("camera streaming")
            self._enter(self._first_arming_phase())
            return
        limit = self.safety.params.camera_ready_timeout
        waited_wall = wall_time.monotonic() - self._sensors_wall_since
        if now - self._phase_since >= limit and waited_wall >= limit:
            self.safety.record(now, "camera", f"no camera frame within {limit:g} s of arming")
            self._fail(f"pre-arm: no camera frame within {limit:g} s")
            self._enter(Phase.IDLE)

    def _airborne(self) -> bool:
        fc = self.link.fc if self.link is not None else None
        return fc is not None and fc.armed and fc.landed_state != mavlink.MAV_LANDED_STATE_ON_GROUND

    def _pump(self) -> None:
        if self.link is not None:
            self.link.poll(self.time())

    def _wait_for_flight_controller(self) -> None:
        """Announce ourselves and wait (bounded) for the first heartbeat and pose."""
        assert self.link is not None
        deadline = wall_time.monotonic() + self.params.connect_timeout
        while wall_time.monotonic() < deadline:
            self.link.tick(self.time())
            t = self.time() + self.period
            self.clock.wait_until(t, self._pump)
            self._requested = self._next_control = self.time()
            fc = self.link.fc
            pose = fc.odometry is not None or (fc.position is not None and fc.attitude is not None)
            if fc.last_heartbeat is not None and pose:
                self._note(
                    f"connected: {self.autopilot.name}, mode {self.autopilot.mode_name(fc.custom_mode)}"
                )
                self._flight_state = FlightState.LANDED if fc.armed else FlightState.DISARMED
                return
        raise BackendError(f"no heartbeat and pose from a flight controller at {self.params.connection}")

    def _fail(self, reason: str) -> None:
        if self.failure is None:
            self.failure = f"{reason} (t = {self.time():.2f} s)"
            self._note(f"FAILED: {self.failure}")
        self._flight_state = FlightState.FAILED

    def _forward_vision(self) -> None:
        """A new external pose (motion capture, VIO) goes to the flight controller's estimator."""
        pose = self.vision.latest() if self.vision is not None else None
        if pose is not None and pose.stamp != self._vision_stamp:
            self._vision_stamp = pose.stamp
            self.forward_vision(pose.position, pose.yaw, pose.roll, pose.pitch)

    def _control_step(self) -> None:
        """One control period: sequence, safety, setpoint, heartbeat."""
        assert self.link is not None
        now = self.time()
        self.link.tick(now)
        self._forward_vision()
        state = self.state()
        self._last_state = state
        self._watch_flight_controller(state)
        self._sequence(now, state)
        flying = self._phase in (Phase.ACTIVE, Phase.SAFETY_HOLD)
        if self._phase in STREAMING and (flying or self.autopilot.prestream_time > 0):
            self._stream(state)  # ArduPilot: nothing before ACTIVE (a ground hold would undo its take-off)

    def _watch_flight_controller(self, state: VehicleState) -> None:
        assert self.link is not None
        fc, now = self.link.fc, self.time()
        flying_phases = (Phase.ACTIVE, Phase.SAFETY_HOLD, Phase.LANDING, Phase.TAKEOFF_CMD)
        if self._phase is not Phase.STOPPED and self._flight_state is not FlightState.FAILED:
            camera = self.camera.waiting_since() if self.camera is not None else None
            airborne = self._phase in flying_phases
            facts = Facts(
                now,
                state.position if airborne else None,
                heartbeat_age=self.link.heartbeat_age(now),
                camera_waiting_since=camera if airborne else None,
            )
            event = self.safety.check(facts)
            if event is not None:
                self._fail(f"safety: {event.outcome}")
                if self._phase in (Phase.ACTIVE, Phase.TAKEOFF_CMD):
                    self._hold = self._target = self._stop.start(state, now)
                    self._enter(Phase.SAFETY_HOLD)
                    where = np.round(state.position, 2).tolist()
                    self._note(f"holding at {where} for {self._stop.hold_time:g} s")
                elif self._phase in (Phase.SENSORS, Phase.PRESTREAM, Phase.MODE, Phase.ARM):
                    self._enter(Phase.IDLE)
        if fc.system_status == mavlink.MAV_STATE_CRITICAL and self._phase is not Phase.IDLE:
            self._fail("the flight controller reports CRITICAL (crash?)")
        expected = self.autopilot.offboard_mode(self.params.control)
        if self._phase in (Phase.ACTIVE, Phase.SAFETY_HOLD) and not self.autopilot.is_mode(
            fc.custom_mode, expected
        ):
            mode = self.autopilot.mode_name(fc.custom_mode)
            self.safety.record(now, "takeover", f"mode {mode}: setpoints stopped")
            self._fail(f"the flight controller left {expected} (mode {mode}): pilot took over")
            self._enter(Phase.STOPPED)
        if self._phase in (Phase.ACTIVE, Phase.SAFETY_HOLD, Phase.LANDING) and not fc.armed:
            if self._phase is Phase.LANDING:
                if self._flight_state is not FlightState.FAILED:
                    self._flight_state = FlightState.DISARMED
                self._enter(Phase.IDLE)
                self._note("disarmed")
            else:
                self._fail("the flight controller disarmed in flight")
                self._enter(Phase.STOPPED)

    def _sequence(self, now: float, state: VehicleState) -> None:
        assert self.link is not None
        fc, prm = self.link.fc, self.params
        phase = self._phase
        if phase is Phase.SENSORS:
            self._await_camera(now)
            return
        if phase is Phase.PRESTREAM and now - self._phase_since >= self.autopilot.prestream_time - 1e-9:
            self._enter(Phase.MODE)
            phase = Phase.MODE
        if phase is Phase.MODE:
            mode = self.autopilot.offboard_mode(prm.control)
            if (
                self.autopilot.is_mode(fc.custom_mode, mode)
                and self.link.ack(MAV_CMD_DO_SET_MODE)
                in (
                    None,
                    mavlink.MAV_RESULT_ACCEPTED,
                )
                and self._sent_at is not None
            ):
                self._note(f"mode {mode}")
                self._enter(Phase.ARM)
            else:
                self._retry(now, MAV_CMD_DO_SET_MODE, self.autopilot.set_mode_params(mode), f"mode {mode}")
        elif phase is Phase.ARM:
            if fc.armed and self._sent_at is not None:
                self._note("armed")
                if self._flight_state is not FlightState.FAILED:
                    self._flight_state = FlightState.LANDED
                if self.autopilot.takeoff_command and prm.control == "position":
                    self._enter(Phase.TAKEOFF_CMD)
                else:
                    self._enter(Phase.ACTIVE)
            else:
                self._retry(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), "arming")
        elif phase is Phase.TAKEOFF_CMD:
            if self._takeoff_target is None:
                return
            if self.link.ack(mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_ACCEPTED:
                self._enter(Phase.ACTIVE)
            else:
                alt = float(self._takeoff_target.position[2] - prm.ground_z)
                self._retry(now, mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, 0, 0, alt), "take-off")
        if self._phase is Phase.ACTIVE and self._flight_state is not FlightState.FAILED:
            if self._flight_state is FlightState.LANDED and self._takeoff_target is not None:
                self._flight_state = FlightState.TAKING_OFF
                self.loop.restart(state.position)
            if (
                self._flight_state is FlightState.TAKING_OFF
                and self._target is not None
                and float(np.linalg.norm(state.position - self._target.position)) < prm.takeoff_tolerance
            ):
                self._flight_state = FlightState.FLYING
                self._note(f"flying at {state.position[2]:.2f} m")
        if self._phase is Phase.SAFETY_HOLD and self._stop.land_due(now):
            self._send_land()
        if (
            self._phase is Phase.LANDING
            and fc.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
            and self._flight_state is FlightState.LANDING
        ):
            self._flight_state = FlightState.LANDED
            self._note("landed")

    def _retry(self, now: float, command: int, params: tuple[float, ...], what: str) -> None:
        assert self.link is not None
        due = self._sent_at is None or now - self._sent_at >= self.params.command_timeout - 1e-9
        if not due:
            return
        if self._tries >= self.params.command_retries:
            result = self.link.ack(command)
            texts = "; ".join(self.link.fc.texts[-2:])
            self._fail(f"{what} refused (ACK {result}{', ' + texts if texts else ''})")
            self._enter(Phase.IDLE)
            return
        self.link.command(command, params, now)
        self._sent_at = now
        self._tries += 1

    def _send_land(self) -> None:
        assert self.link is not None
        self.link.command(mavlink.MAV_CMD_NAV_LAND, (), self.time())
        self._enter(Phase.LANDING)
        if self._flight_state is not FlightState.FAILED:
            self._flight_state = FlightState.LANDING
        self._note("landing")

    def _stream(self, state: VehicleState) -> None:
        """One setpoint: hold before take-off and in a safety hold, the target otherwise."""
        assert self.link is not None
        flying = self._phase is Phase.ACTIVE and self._flight_state in (
            FlightState.TAKING_OFF,
            FlightState.FLYING,
        )
        if self._phase is Phase.SAFETY_HOLD:
            flying = True
        target = self._target if (flying and self._target is not None) else self._hold
        if target is None:
            target = Reference(state.position.copy(), state.yaw)
        system, component = self.link.target
        ms = int(self.time() * 1000) & 0xFFFFFFFF
        if self.params.control == "position":
            x, y, z = enu_ned.enu_to_ned(target.position)
            yaw = enu_ned.yaw_enu_to_ned(target.yaw)
            self.link.mav.set_position_target_local_ned_send(
                ms,
                system,
                component,
                mavlink.MAV_FRAME_LOCAL_NED,
                POSITION_YAW_MASK,
                x,
                y,
                z,
                0,
                0,
                0,
                0,
                0,
                0,
                yaw,
                0,
            )
            self.link.count("SET_POSITION_TARGET_LOCAL_NED")
            return
        if not flying:
            roll = pitch = 0.0
            thrust = 0.0
            self.loop.idle(state.position)
            self._yaw_sp = state.yaw
        else:
            x = np.concatenate([state.position, state.velocity, [state.roll, state.pitch]])
            u = self.loop.step(
                x,
                state.yaw,
                target.position,
                target.yaw,
                self.time(),
                estimate_hover=self._flight_state is FlightState.FLYING,
            )
            self.last_nmpc = u.result
            roll, pitch = u.roll, u.pitch
            thrust = u.thrust / GRAVITY * self.params.hover_thrust
            # ψ_sp: the measured yaw plus ψ̇ integrated over the FC's yaw time constant (yaw_lead = 1 /
            # MC_YAW_P), so that the FC's P loop on ψ_sp turns at the commanded ψ̇ — the same yaw dynamics
            # as the simulation's rate command. Kept within 0.5 rad of the measured yaw.
            ahead = max(-0.5, min(0.5, u.yaw_rate * self.params.yaw_lead))
            self._yaw_sp = wrap_angle(state.yaw + ahead)
        q = enu_ned.attitude_quaternion_ned(roll, pitch, self._yaw_sp)
        self.link.mav.set_attitude_target_send(
            ms,
            system,
            component,
            ATTITUDE_MASK,
            [float(v) for v in q],
            0,
            0,
            0,
            float(np.clip(thrust, 0.0, 1.0)),
        )
        self.link.count("SET_ATTITUDE_TARGET")


def with_defaults(params: MavlinkParams, **changes: object) -> MavlinkParams:
    """A copy of ``params`` with ``changes`` (tests, tools)."""
    return replace(params, **changes)  # type: ignore[arg-type]
