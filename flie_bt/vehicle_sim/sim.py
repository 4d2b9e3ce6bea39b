"""The loopback flight controller: PX4's offboard rules in front of the PyBullet vehicle, over MAVLink.

What it emulates (and tests hold it to):

* **Modes** as PX4 encodes them (``flie_bt.backends.mavlink.px4``); it boots in POSCTL, disarmed.
  MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM and MAV_CMD_NAV_LAND are acknowledged with
  COMMAND_ACK; anything else is MAV_RESULT_UNSUPPORTED.
* **OFFBOARD** is refused (MAV_RESULT_TEMPORARILY_REJECTED and a STATUSTEXT) unless valid setpoints have
  been arriving without a gap longer than ``offboard_loss_timeout`` for ``offboard_stream_time``; in
  OFFBOARD, a gap longer than ``offboard_loss_timeout`` is offboard loss: it switches to
  ``offboard_loss_mode`` (AUTO.LAND, PX4's COM_OBL_ACT default) and says so in a STATUSTEXT.
* **Setpoints**: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with the position used (velocity
  all used or all ignored, accelerations ignored) flies the airframe's own position loop;
  SET_ATTITUDE_TARGET with the attitude and thrust used and the body rates all ignored or all used,
  a unit quaternion (±1e-3) and thrust in [0, 1] flies the attitude (thrust / ``hover_thrust`` · g). Any
  other setpoint is rejected (STATUSTEXT, counted in :attr:`VehicleSim.rejected`, not proof of life).
* **Telemetry**: HEARTBEAT 1 Hz; ATTITUDE and LOCAL_POSITION_NED every ``telemetry_period``;
  EXTENDED_SYS_STATE 5 Hz. Auto-disarm ``disarm_after_land`` s after landing.
* **Time**: in lock-step (default) the simulation advances only when the client asks on the side channel
  (:mod:`.channel`), in control periods (0.05 s); in free-run it follows the wall clock x ``time_scale``.
* **ArduCopter flavour** (``autopilot="ardupilot"``): ArduCopter mode numbers, boots in STABILIZE;
  GUIDED / GUIDED_NOGPS need no prior stream; in GUIDED, MAV_CMD_NAV_TAKEOFF (param7 = altitude) takes
  off and position targets are ignored on the ground; LAND lands. No offboard-loss rule.
* **Faults** for tests: :meth:`VehicleSim.cut_link` (radio loss both ways), :meth:`VehicleSim.stall_camera`,
  :meth:`VehicleSim.pilot_takeover` (the mode switch), :meth:`VehicleSim.glitch_position` (an estimator
  jump in the reported LOCAL_POSITION_NED).
"""

from __future__ import annotations

import contextlib
import math
import queue
import select
import socket
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.backends.base import FlightState, Reference
from flie_bt.backends.mavlink import ardupilot, frames, px4
from flie_bt.backends.mavlink.link import mavlink, mavutil
from flie_bt.backends.pybullet import CameraParams, PoseNoiseParams, SimulationParams, load_world
from flie_bt.backends.pybullet.world import World
from flie_bt.perception.camera import rotation_rpy
from flie_bt.vehicle_sim import channel
from flie_bt.vehicle_sim.airframe import Airframe

GRAVITY = 9.81
ARM_FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces a disarm in flight

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (POSITION_TARGET_TYPEMASK)
PT_POS = 0b111
PT_VEL = 0b111 << 3
PT_ACC = 0b111 << 6
PT_FORCE = 1 << 9
PT_YAW = 1 << 10
PT_YAW_RATE = 1 << 11
# SET_ATTITUDE_TARGET type_mask bits (ATTITUDE_TARGET_TYPEMASK)
AT_RATES = 0b111
AT_THRUST = 1 << 6
AT_ATTITUDE = 1 << 7


@dataclass(frozen=True)
class FcParams:
    """The emulated PX4's rules and rates."""

    hover_thrust: float = 0.5  # normalised thrust that hovers (PX4's MPC_THR_HOVER)
    offboard_stream_time: float = 0.5  # s of unbroken valid setpoints before OFFBOARD is allowed
    offboard_loss_timeout: float = 0.5  # s without a setpoint: offboard loss (> 2 Hz required)
    offboard_loss_mode: str = "AUTO.LAND"  # PX4 COM_OBL_ACT
    telemetry_period: float = 0.05  # s: ATTITUDE + LOCAL_POSITION_NED
    disarm_after_land: float = 1.0  # s on the ground in AUTO.LAND before auto-disarm (COM_DISARM_LAND)
    quaternion_tolerance: float = 1e-3
    local_position: bool = True  # stream ATTITUDE + LOCAL_POSITION_NED
    odometry: bool = False  # stream ODOMETRY (LOCAL_NED pose, BODY_FRD velocity, as PX4 does)


@dataclass
class Setpoint:
    """The last accepted setpoint (ENU)."""

    kind: str  # "position" | "attitude"
    position: np.ndarray | None = None
    yaw: float | None = None
    attitude: tuple[float, float, float, float] | None = None  # roll, pitch, yaw, thrust m/s²
    thrust: float | None = None  # SET_ATTITUDE_TARGET.thrust as sent (0..1)


@dataclass
class Counters:
    """What the simulator received (for tests and the log)."""

    setpoints: int = 0
    vision: int = 0
    companion_heartbeats: int = 0
    commands: dict[int, int] = field(default_factory=dict)
    modes: list[tuple[float, str]] = field(default_factory=list)  # (time, mode) on every change


class VehicleSim:
    """A loopback PX4 in front of a simulated vehicle. ``start()`` runs it in a thread, ``run()`` here."""

    def __init__(
        self,
        world: World | str | Path,
        *,
        mavlink_address: str = "udpin:127.0.0.1:0",
        channel_address: str = "127.0.0.1:0",
        lockstep: bool = True,
        time_scale: float = 1.0,
        autopilot: str = "px4",
        fc: FcParams = FcParams(),
        sim: SimulationParams = SimulationParams(),  # noqa: B008
        camera: CameraParams = CameraParams(),  # noqa: B008
        pose: PoseNoiseParams = PoseNoiseParams(),  # noqa: B008
        seed: int = 0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if not isinstance(world, World):
            world = load_world(Path(world))
        self.params = fc
        self.lockstep = lockstep
        self.time_scale = time_scale
        self.log = log or (lambda text: None)
        self.airframe = Airframe(world, sim=sim, camera=camera, pose=pose, seed=seed)
        self._glitch = np.zeros(3)
        self.period = 1.0 / sim.control_rate
        if autopilot not in ("px4", "ardupilot"):
            raise ValueError(f"autopilot must be 'px4' or 'ardupilot', got {autopilot!r}")
        self.autopilot = autopilot
        px = autopilot == "px4"
        self.guided_modes = ("OFFBOARD",) if px else ("GUIDED", "GUIDED_NOGPS")
        self.land_mode = "AUTO.LAND" if px else "LAND"
        self.mode = "POSCTL" if px else "STABILIZE"
        self.setpoint: Setpoint | None = None
        self.rejected: list[str] = []
        self.counters = Counters()
        self.texts: list[str] = []
        self.last_vision: Any = None
        self._stream_start: float | None = None
        self._last_setpoint: float | None = None
        self._landed_since: float | None = None
        self._next_telemetry = 0.0
        self._next_heartbeat = 0.0
        self._next_extended = 0.0
        self._granted = 0.0
        self._pending_steps: list[tuple[int, float]] = []
        self._pending_frames: list[int] = []
        self._link_cut = False
        self._camera_stalled = False
        self._actions: queue.Queue[Callable[[], None]] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.mav = mavutil.mavlink_connection(mavlink_address, source_system=1, source_component=1)
        host, port = self.mav.port.getsockname()[:2]
        kind = mavlink_address.split(":", 1)[0]
        self.mavlink_address = f"udpout:{host}:{port}" if kind == "udpin" else mavlink_address
        host, port = channel.parse_address(channel_address)
        self._server = socket.create_server((host, port))
        self._server.setblocking(False)
        self.channel_address = "tcp:{}:{}".format(*self._server.getsockname()[:2])
        self._client: socket.socket | None = None
        self._reader = channel.Reader()

    # ------------------------------------------------------------------ running
    def start(self) -> VehicleSim:
        """Run in a daemon thread (tests); returns self."""
        self._thread = threading.Thread(target=self.run, name="vehicle-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop (and its thread) and release sockets and the physics client."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._close()

    def run(self) -> None:
        """Serve until :meth:`stop` (or Ctrl-C when run in the foreground)."""
        wall0 = _time.monotonic()
        try:
            while not self._stop.is_set():
                self._do_actions()
                self._drain_mavlink()
                self._serve_channel()
                # a step request arrives after the setpoints the client sent before it: read them now
                self._drain_mavlink()
                target = self._granted if self.lockstep else (_time.monotonic() - wall0) * self.time_scale
                stepped = False
                while self.time + self.period <= target + 1e-9 and not self._stop.is_set():
                    self._period()
                    stepped = True
                    self._drain_mavlink()
                    if not self.lockstep:
                        break
                self._answer_steps()
                if not stepped:
                    self._wait(0.002 if not self.lockstep else 0.01)
        finally:
            if self._thread is None:
                self._close()

    @property
    def time(self) -> float:
        """Simulated seconds since boot."""
        return self.airframe.time()

    # ------------------------------------------------------------------ faults (thread-safe)
    def cut_link(self, cut: bool = True) -> None:
        """Drop every MAVLink message in both directions (a radio or cable loss)."""
        self._actions.put(lambda: setattr(self, "_link_cut", cut))

    def stall_camera(self, stalled: bool = True) -> None:
        """Stop answering frame requests (they are answered again when un-stalled)."""
        self._actions.put(lambda: setattr(self, "_camera_stalled", stalled))

    def pilot_takeover(self, mode: str = "POSCTL") -> None:
        """The pilot flips the mode switch: leave OFFBOARD for ``mode`` and hold."""
        self._actions.put(lambda: self._set_mode(mode, "pilot"))

    def glitch_position(self, offset: tuple[float, float, float]) -> None:
        """Add ``offset`` (ENU, m) to the reported LOCAL_POSITION_NED from now on (an estimator jump)."""
        self._actions.put(lambda: setattr(self, "_glitch", np.asarray(offset, dtype=float)))

    def call(self, fn: Callable[[], Any], timeout: float = 5.0) -> Any:
        """Run ``fn`` in the simulator's thread between two periods and return its result (tests)."""
        done: queue.Queue[Any] = queue.Queue()
        self._actions.put(lambda: done.put(fn()))
        return done.get(timeout=timeout)

    # ------------------------------------------------------------------ one control period
    def _period(self) -> None:
        now = self.time
        fc = self.params
        if (
            self.autopilot == "px4"
            and self.mode == "OFFBOARD"
            and (self._last_setpoint is None or now - self._last_setpoint > fc.offboard_loss_timeout)
        ):
            self._text(
                f"offboard lost: no setpoint for {fc.offboard_loss_timeout:g} s, {fc.offboard_loss_mode}"
            )
            self._set_mode(fc.offboard_loss_mode, "failsafe")
        if self.mode in self.guided_modes and self.setpoint is not None and self.armed:
            sp = self.setpoint
            grounded = self.airframe.flight_state is FlightState.LANDED
            if self.autopilot == "ardupilot" and sp.kind == "position" and grounded:
                pass  # ArduCopter GUIDED: position targets wait for MAV_CMD_NAV_TAKEOFF
            elif sp.kind == "position" and sp.position is not None:
                yaw = sp.yaw if sp.yaw is not None else self.airframe.state().yaw
                self.airframe.fly_to(Reference(sp.position, yaw))
            elif sp.attitude is not None:
                self.airframe.command_attitude(*sp.attitude)
        state = self.airframe.flight_state
        if state is FlightState.LANDED and self.mode == self.land_mode:
            self._landed_since = now if self._landed_since is None else self._landed_since
            if now - self._landed_since >= fc.disarm_after_land - 1e-9:
                self.airframe.disarm()
                self._text("landed: disarmed")
        else:
            self._landed_since = None
        self.airframe.advance(self.period)
        self._telemetry()

    @property
    def armed(self) -> bool:
        """Motors armed (LANDED or in the air)."""
        return self.airframe.flight_state not in (FlightState.DISARMED, FlightState.FAILED)

    def _set_mode(self, mode: str, why: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.counters.modes.append((self.time, mode))
        self.log(f"t={self.time:.2f} mode {mode} ({why})")
        if mode == self.land_mode:
            self.airframe.attitude_command = None
            self.airframe.land()
        elif mode not in self.guided_modes:
            self.airframe.hold()

    def _stream_ok(self, now: float) -> bool:
        fc = self.params
        return (
            self._last_setpoint is not None
            and self._stream_start is not None
            and now - self._last_setpoint <= fc.offboard_loss_timeout
            and self._last_setpoint - self._stream_start >= fc.offboard_stream_time - 1e-9
        )

    # ------------------------------------------------------------------ MAVLink in
    def _drain_mavlink(self) -> None:
        while True:
            try:
                msg = self.mav.recv_match(blocking=False)
            except (ConnectionError, OSError):
                return
            if msg is None:
                return
            if self._link_cut:
                continue
            self._handle(msg)

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.counters.companion_heartbeats += 1
        elif kind == "COMMAND_LONG":
            self.counters.commands[msg.command] = self.counters.commands.get(msg.command, 0) + 1
            result = self._command(msg)
            self._send(lambda m: m.command_ack_send(msg.command, result))
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._position_target(msg)
        elif kind == "SET_ATTITUDE_TARGET":
            self._attitude_target(msg)
        elif kind == "VISION_POSITION_ESTIMATE":
            self.counters.vision += 1
            self.last_vision = msg

    def _command(self, msg: Any) -> int:
        cmd = msg.command
        state = self.airframe.flight_state
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 >= 0.5:
                if state is FlightState.FAILED:
                    return mavlink.MAV_RESULT_DENIED
                if state is FlightState.DISARMED:
                    self.airframe.arm()
                    self.log(f"t={self.time:.2f} armed")
                return mavlink.MAV_RESULT_ACCEPTED
            if state in (FlightState.LANDED, FlightState.DISARMED) or int(msg.param2) == ARM_FORCE_MAGIC:
                self.airframe.disarm()
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        if cmd == px4.MAV_CMD_DO_SET_MODE:
            if not int(msg.param1) & px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return mavlink.MAV_RESULT_DENIED
            if self.autopilot == "px4":
                name = px4.mode_name((int(msg.param2) << 16) | (int(msg.param3) << 24))
            else:
                name = ardupilot.mode_name(int(msg.param2))
            if name.startswith("UNKNOWN"):
                return mavlink.MAV_RESULT_DENIED
            if name == "OFFBOARD" and not self._stream_ok(self.time):
                self._text("OFFBOARD refused: no offboard setpoint stream")
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            self._set_mode(name, "commanded")
            return mavlink.MAV_RESULT_ACCEPTED
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            if state not in (FlightState.FLYING, FlightState.TAKING_OFF, FlightState.LANDING):
                return mavlink.MAV_RESULT_DENIED
            self._set_mode(self.land_mode, "commanded")
            return mavlink.MAV_RESULT_ACCEPTED
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF and self.autopilot == "ardupilot":
            if self.mode != "GUIDED" or state is not FlightState.LANDED or not msg.param7 > 0:
                return mavlink.MAV_RESULT_DENIED
            self.airframe.takeoff(float(msg.param7))
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _reject(self, what: str) -> None:
        self.rejected.append(what)
        self._text(f"rejected {what}")

    def _accept_setpoint(self, setpoint: Setpoint) -> None:
        now = self.time
        if self._last_setpoint is None or now - self._last_setpoint > self.params.offboard_loss_timeout:
            self._stream_start = now
        self._last_setpoint = now
        self.setpoint = setpoint
        self.counters.setpoints += 1

    def _position_target(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        name = "SET_POSITION_TARGET_LOCAL_NED"
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return self._reject(
                f"{name}: coordinate_frame {msg.coordinate_frame}, expected MAV_FRAME_LOCAL_NED"
            )
        if mask & PT_POS:
            return self._reject(f"{name}: position not used (type_mask {mask:#x})")
        if (mask & PT_VEL) not in (0, PT_VEL) or (mask & PT_ACC) != PT_ACC:
            return self._reject(f"{name}: mixed velocity mask or accelerations used (type_mask {mask:#x})")
        values = [msg.x, msg.y, msg.z, msg.yaw]
        if not all(math.isfinite(v) for v in values):
            return self._reject(f"{name}: non-finite values")
        position = frames.ned_to_enu([msg.x, msg.y, msg.z])
        yaw = None if mask & PT_YAW else frames.yaw_ned_to_enu(msg.yaw)
        self._accept_setpoint(Setpoint("position", position=position, yaw=yaw))
        return None

    def _attitude_target(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        name = "SET_ATTITUDE_TARGET"
        if (mask & AT_RATES) not in (0, AT_RATES):
            return self._reject(f"{name}: mixed body-rate mask (type_mask {mask:#x})")
        if mask & (AT_ATTITUDE | AT_THRUST):
            return self._reject(f"{name}: attitude and thrust must both be used (type_mask {mask:#x})")
        q = np.asarray(msg.q, dtype=float)
        if not (np.all(np.isfinite(q)) and math.isfinite(msg.thrust)):
            return self._reject(f"{name}: non-finite values")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > self.params.quaternion_tolerance:
            return self._reject(f"{name}: non-unit quaternion (|q| = {norm:.4f})")
        if not 0.0 <= msg.thrust <= 1.0:
            return self._reject(f"{name}: thrust {msg.thrust:.3f} outside [0, 1]")
        roll, pitch, yaw = frames.attitude_from_quaternion_ned(q)
        thrust = msg.thrust / self.params.hover_thrust * GRAVITY
        self._accept_setpoint(Setpoint("attitude", attitude=(roll, pitch, yaw, thrust), thrust=msg.thrust))
        return None

    # ------------------------------------------------------------------ MAVLink out
    def _send(self, fn: Callable[[Any], None]) -> None:
        if self._link_cut:
            return
        with contextlib.suppress(OSError):  # nobody listening yet
            fn(self.mav.mav)

    def _text(self, text: str) -> None:
        self.texts.append(text)
        self.log(f"t={self.time:.2f} {text}")
        self._send(lambda m: m.statustext_send(mavlink.MAV_SEVERITY_WARNING, text[:50].encode()))

    def _telemetry(self) -> None:
        now = self.time
        ms = round(now * 1000.0)
        if now >= self._next_heartbeat - 1e-9:
            self._next_heartbeat += 1.0
            base = px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
            )
            status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
            if self.airframe.flight_state is FlightState.FAILED:
                status = mavlink.MAV_STATE_CRITICAL
            if self.autopilot == "px4":
                mode, kind = px4.custom_mode(self.mode), mavlink.MAV_AUTOPILOT_PX4
            else:
                mode, kind = ardupilot.COPTER_MODES[self.mode], mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
            self._send(lambda m: m.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, kind, base, mode, status))
        if now >= self._next_telemetry - 1e-9:
            self._next_telemetry += self.params.telemetry_period
            est = self.airframe.measure()  # fresh, as an estimator streams it (not the last control step's)
            roll, pitch, yaw = frames.euler_enu_to_ned(est.roll, est.pitch, est.yaw)
            rates = frames.flu_to_frd(self.airframe.body_rates)
            pos, vel = frames.enu_to_ned(est.position + self._glitch), frames.enu_to_ned(est.velocity)
            if self.params.local_position:
                self._send(lambda m: m.attitude_send(ms, roll, pitch, yaw, *rates))
                self._send(lambda m: m.local_position_ned_send(ms, *pos, *vel))
            if self.params.odometry:
                r_ned = frames.rotation_enu_to_ned(rotation_rpy(est.roll, est.pitch, est.yaw))
                q = [float(v) for v in frames.quaternion_from_rotation(r_ned)]
                v_body = r_ned.T @ vel
                nan = [math.nan] * 21
                self._send(
                    lambda m: m.odometry_send(
                        ms * 1000,
                        mavlink.MAV_FRAME_LOCAL_NED,
                        mavlink.MAV_FRAME_BODY_FRD,
                        *pos,
                        q,
                        *v_body,
                        *rates,
                        nan,
                        nan,
                    )
                )
        if now >= self._next_extended - 1e-9:
            self._next_extended += 0.2
            landed = {
                FlightState.DISARMED: mavlink.MAV_LANDED_STATE_ON_GROUND,
                FlightState.LANDED: mavlink.MAV_LANDED_STATE_ON_GROUND,
                FlightState.TAKING_OFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
                FlightState.FLYING: mavlink.MAV_LANDED_STATE_IN_AIR,
                FlightState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
            }.get(self.airframe.flight_state, mavlink.MAV_LANDED_STATE_UNDEFINED)
            self._send(lambda m: m.extended_sys_state_send(mavlink.MAV_VTOL_STATE_MC, landed))

    # ------------------------------------------------------------------ side channel
    def _serve_channel(self) -> None:
        try:
            client, _ = self._server.accept()
        except (BlockingIOError, OSError):
            client = None
        if client is not None:
            if self._client is not None:
                self._client.close()
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client.setblocking(False)
            self._client, self._reader = client, channel.Reader()
            self._pending_steps, self._pending_frames = [], []
        if self._client is None:
            return
        try:
            while True:
                data = self._client.recv(1 << 16)
                if not data:
                    self._client.close()
                    self._client = None
                    return
                for header, _ in self._reader.feed(data):
                    self._request(header)
        except BlockingIOError:
            pass
        except OSError:
            self._client = None
            return
        if not self._camera_stalled:
            for rid in self._pending_frames:
                self._reply(self._frame_reply(rid))
            self._pending_frames = []

    def _request(self, header: dict[str, Any]) -> None:
        op, rid = header.get("op"), int(header.get("id", 0))
        if op == "hello":
            self._reply(
                channel.encode({"op": "hello", "id": rid, "lockstep": self.lockstep, "time": self.time})
            )
        elif op == "step":
            until = float(header.get("until", self.time))
            if self.lockstep:
                self._granted = max(self._granted, until)
            self._pending_steps.append((rid, until))
        elif op == "frame":
            self._pending_frames.append(rid)
        else:
            self._reply(channel.encode({"op": "error", "id": rid, "message": f"unknown op {op!r}"}))

    def _answer_steps(self) -> None:
        keep = []
        for rid, until in self._pending_steps:
            if not self.lockstep or self.time + 1e-9 >= until or self.time + self.period > until + 1e-9:
                self._reply(channel.encode({"op": "time", "id": rid, "time": self.time}))
            else:
                keep.append((rid, until))
        self._pending_steps = keep

    def _frame_reply(self, rid: int) -> bytes:
        f = self.airframe.frame()
        return channel.frame_message(
            rid, channel.Frame(self.time, f.depth, f.rgb, f.intrinsics, f.T_world_optical)
        )

    def _reply(self, data: bytes) -> None:
        if self._client is None:
            return
        try:
            self._client.setblocking(True)
            self._client.sendall(data)
            self._client.setblocking(False)
        except OSError:
            self._client = None

    def _wait(self, timeout: float) -> None:
        fds = [self.mav.port, self._server] + ([self._client] if self._client is not None else [])
        try:
            select.select(fds, [], [], timeout)
        except (OSError, ValueError):
            _time.sleep(timeout)

    def _do_actions(self) -> None:
        while True:
            try:
                action = self._actions.get_nowait()
            except queue.Empty:
                return
            action()

    def _close(self) -> None:
        for closer in (
            lambda: self._client.close() if self._client is not None else None,
            self._server.close,
            self.mav.close,
            self.airframe.close,
        ):
            with contextlib.suppress(Exception):
                closer()
