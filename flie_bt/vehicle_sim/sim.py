"""The loopback flight controller: PX4's offboard rules in front of the PyBullet vehicle, over MAVLink.

What it emulates (and tests hold it to):

* **Modes** as PX4 encodes them (``flie_bt.backends.mavlink.px4``); it boots in POSCTL, disarmed.
  MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LAND,
  MAV_CMD_REQUEST_MESSAGE, MAV_CMD_SET_MESSAGE_INTERVAL and MAV_CMD_GET_MESSAGE_INTERVAL are
  acknowledged with COMMAND_ACK; anything else is MAV_RESULT_UNSUPPORTED.
* **Take-off** (PX4): MAV_CMD_NAV_TAKEOFF when armed on the ground enters AUTO.TAKEOFF and climbs to
  param7 (AMSL) or, when param7 is NaN, MIS_TAKEOFF_ALT above home; there it switches to AUTO.LOITER.
* **OFFBOARD** is refused (MAV_RESULT_TEMPORARILY_REJECTED and a STATUSTEXT) unless the last valid
  setpoint is younger than COM_OF_LOSS_T (PX4's ``offboardCheck.cpp``: one recent setpoint is enough);
  in OFFBOARD, a gap longer than COM_OF_LOSS_T is offboard loss: it switches to ``offboard_loss_mode``
  (AUTO.LAND) and says so in a STATUSTEXT.
* **Setpoints**: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED, accelerations ignored, with the
  position used (velocity all used or all ignored; a velocity is feed-forward the position loop does not
  take) or velocity only (position all ignored: the airframe tracks a point moved at that velocity, held
  within ``velocity_leash`` of the vehicle, as PX4's position controller tracks velocity);
  SET_ATTITUDE_TARGET with the attitude and thrust used and the body rates all ignored or all used,
  a unit quaternion (±1e-3) and thrust in [0, 1] flies the attitude (thrust / hover thrust · g). Any
  other setpoint is rejected (STATUSTEXT, counted in :attr:`VehicleSim.rejected`, not proof of life).
* **Telemetry** (:mod:`.telemetry`): PX4's onboard-link streams and rates, GNSS, battery, home; the
  parameter protocol over the parameters it implements (:mod:`.params`). Auto-disarm COM_DISARM_LAND
  (DISARM_DELAY) s after landing.
* **Time**: in lock-step (default) the simulation advances only when the client asks on the side channel
  (:mod:`flie_bt.backends.mavlink.channel`), in control periods (0.05 s); in free-run it follows the wall
  clock x ``time_scale``.
* **ArduCopter flavour** (``autopilot="ardupilot"``): ArduCopter mode numbers, boots in STABILIZE;
  GUIDED / GUIDED_NOGPS need no prior stream; in GUIDED, MAV_CMD_NAV_TAKEOFF (param7 = altitude above
  home) takes off and position or velocity targets are ignored on the ground; LAND lands; BRAKE, LOITER
  and POSHOLD hold. No offboard-loss rule; its parameters are ArduCopter's (C-cast encoding).
* **ROS 2** (``ros2=Ros2Params(...)``, the ``ros2`` extra): the vehicle also publishes its camera (depth,
  colour, CameraInfo at ``ros2_camera_rate`` Hz of simulated time) and its true pose every control
  period on the drivers' topics (:mod:`flie_bt.ros2.loopback`), standing in for a RealSense and a mocap;
  it also stands in for MAVROS: a PoseStamped on ``setpoint_topic`` (ENU) is a position setpoint, as
  MAVROS's setpoint_position plugin sends it on as SET_POSITION_TARGET_LOCAL_NED.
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

from flie_bt.backends.mavlink import ardupilot, channel, enu_ned, px4
from flie_bt.backends.mavlink.link import mavlink, mavutil
from flie_bt.backends.pybullet import CameraParams, PoseNoiseParams, SimulationParams, load_world
from flie_bt.backends.pybullet.world import World
from flie_bt.platform import FlightState, Reference
from flie_bt.vehicle_sim.airframe import Airframe
from flie_bt.vehicle_sim.params import ParamTable, ardupilot_params, param_name, px4_params
from flie_bt.vehicle_sim.telemetry import ONBOARD_RATES, ORIGIN_ALT, Telemetry, message_id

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

# The simulator serves every frame it renders with its RGB (over the channel, to ROS 2): one rasteriser
# pass for both is then cheaper than a ray-cast depth plus a deferred RGB pass (docs/worlds.md).
SERVED_CAMERA = CameraParams(depth_source="raster")


@dataclass(frozen=True)
class FcParams:
    """The emulated PX4's rules and rates."""

    hover_thrust: float = 0.5  # normalised thrust that hovers (PX4's MPC_THR_HOVER)
    offboard_loss_timeout: float = 1.0  # s: PX4's COM_OF_LOSS_T default (entry and loss)
    offboard_loss_mode: str = "AUTO.LAND"  # PX4 COM_OBL_ACT
    takeoff_altitude: float = 2.5  # m above home: PX4's MIS_TAKEOFF_ALT default (ArduCopter: PILOT_TKOFF_ALT)
    velocity_leash: float = 1.0  # m: how far a velocity setpoint's tracked point may run ahead
    disarm_after_land: float = 1.0  # s on the ground in AUTO.LAND before auto-disarm (COM_DISARM_LAND)
    quaternion_tolerance: float = 1e-3
    local_position: bool = True  # stream ATTITUDE + LOCAL_POSITION_NED
    odometry: bool = False  # stream ODOMETRY (LOCAL_NED pose, BODY_FRD velocity, as PX4 does)


@dataclass
class Setpoint:
    """The last accepted setpoint (ENU)."""

    kind: str  # "position" | "velocity" | "attitude"
    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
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
        camera: CameraParams = SERVED_CAMERA,
        pose: PoseNoiseParams = PoseNoiseParams(),  # noqa: B008
        seed: int = 0,
        log: Callable[[str], None] | None = None,
        ros2: Any = None,
        ros2_camera_rate: float = 10.0,
        ros2_depth_encoding: str = "16UC1",
    ) -> None:
        if not isinstance(world, World):
            world = load_world(Path(world))
        self.params = fc
        self.lockstep = lockstep
        self.time_scale = time_scale
        self.log = log or (lambda text: None)
        self.airframe = Airframe(world, sim=sim, camera=camera, pose=pose, seed=seed)
        self.glitch = np.zeros(3)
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
        self._last_setpoint: float | None = None
        self._carrot: np.ndarray | None = None  # the point a velocity setpoint moves
        self._landed_since: float | None = None
        if px:
            self.param_table = ParamTable(
                px4_params(
                    takeoff_altitude=fc.takeoff_altitude,
                    offboard_loss_timeout=fc.offboard_loss_timeout,
                    disarm_after_land=fc.disarm_after_land,
                    hover_thrust=fc.hover_thrust,
                ),
                bytewise=True,
            )
        else:
            self.param_table = ParamTable(
                ardupilot_params(
                    takeoff_altitude=fc.takeoff_altitude,
                    disarm_after_land=fc.disarm_after_land,
                    hover_thrust=fc.hover_thrust,
                ),
                bytewise=False,
            )
        rates = dict(ONBOARD_RATES)
        if not fc.local_position:
            del rates["ATTITUDE"], rates["LOCAL_POSITION_NED"]
        if not fc.odometry:
            del rates["ODOMETRY"]
        self.telemetry = Telemetry(self, rates)
        self._ros2_node: Any = None
        self._ros2_out: Any = None
        self._ros2_period = 1.0 / ros2_camera_rate
        self._ros2_next_frame = 0.0
        if ros2 is not None:
            from flie_bt.ros2.loopback import VehiclePublisher
            from flie_bt.ros2.node import Ros2Node

            self._ros2_node = Ros2Node("flie_vehicle_sim", ros2.domain_id)
            self._ros2_out = VehiclePublisher(self._ros2_node.node, ros2, ros2_depth_encoding)
            self._ros2_out.on_setpoint(self._ros2_node.node, ros2, self._ros2_setpoint)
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
        self._actions.put(lambda: setattr(self, "glitch", np.asarray(offset, dtype=float)))

    def call(self, fn: Callable[[], Any], timeout: float = 5.0) -> Any:
        """Run ``fn`` in the simulator's thread between two periods and return its result (tests)."""
        done: queue.Queue[Any] = queue.Queue()
        self._actions.put(lambda: done.put(fn()))
        return done.get(timeout=timeout)

    # ------------------------------------------------------------------ one control period
    def _period(self) -> None:
        now = self.time
        fc = self.params
        loss = self.offboard_loss_timeout
        if (
            self.autopilot == "px4"
            and self.mode == "OFFBOARD"
            and (self._last_setpoint is None or now - self._last_setpoint > loss)
        ):
            self._text(f"offboard lost: no setpoint for {loss:g} s, {fc.offboard_loss_mode}")
            self._set_mode(fc.offboard_loss_mode, "failsafe")
        if self.mode == "AUTO.TAKEOFF" and self.airframe.flight_state is FlightState.FLYING:
            self._set_mode("AUTO.LOITER", "take-off done")
        if self.mode in self.guided_modes and self.setpoint is not None and self.armed:
            self._fly_setpoint(self.setpoint)
        state = self.airframe.flight_state
        if state is FlightState.LANDED and self.mode == self.land_mode:
            self._landed_since = now if self._landed_since is None else self._landed_since
            if now - self._landed_since >= self.disarm_delay - 1e-9:
                self.airframe.disarm()
                self._text("landed: disarmed")
        else:
            self._landed_since = None
        self.airframe.advance(self.period)
        self.telemetry.tick(self.period)
        if self._ros2_out is not None:
            self._publish_ros2()

    def _ros2_setpoint(self, position: np.ndarray, yaw: float) -> None:
        """A MAVROS setpoint_position/local message (from the ROS 2 thread): a position setpoint."""
        self._actions.put(lambda: self._accept_setpoint(Setpoint("position", position=position, yaw=yaw)))

    def _publish_ros2(self) -> None:
        now = self.time
        self._ros2_out.publish_pose(self.airframe.true_state(), now)
        if now >= self._ros2_next_frame - 1e-9 and not self._camera_stalled:
            self._ros2_next_frame = max(self._ros2_next_frame + self._ros2_period, now)
            f = self.airframe.frame()
            if f is not None:  # lock-step: the clock waits for delivery (bounded), see ros2.loopback
                self._ros2_out.publish_frame(f, now, wait=2.0 if self.lockstep else 0.0)

    def _fly_setpoint(self, sp: Setpoint) -> None:
        grounded = self.airframe.flight_state is FlightState.LANDED
        if sp.kind != "velocity":
            self._carrot = None
        if self.autopilot == "ardupilot" and sp.kind in ("position", "velocity") and grounded:
            return  # ArduCopter GUIDED: position and velocity targets wait for MAV_CMD_NAV_TAKEOFF
        yaw = sp.yaw if sp.yaw is not None else self.airframe.state().yaw
        if sp.kind == "position" and sp.position is not None:
            self.airframe.fly_to(Reference(sp.position, yaw))
        elif sp.kind == "velocity" and sp.velocity is not None:
            here = self.airframe.state().position
            carrot = here.copy() if self._carrot is None else self._carrot + sp.velocity * self.period
            ahead = carrot - here
            leash = self.params.velocity_leash
            dist = float(np.linalg.norm(ahead))
            self._carrot = here + ahead * (leash / dist) if dist > leash else carrot
            if not grounded or sp.velocity[2] > 0:  # on the ground a velocity setpoint only climbs
                self.airframe.fly_to(Reference(self._carrot, yaw))
        elif sp.attitude is not None:
            self.airframe.command_attitude(*sp.attitude)

    # ------------------------------------------------------------------ parameters the rules read
    @property
    def offboard_loss_timeout(self) -> float:
        """COM_OF_LOSS_T (PX4; ArduCopter has no such rule and keeps FcParams' value)."""
        table = self.param_table.by_name
        return table["COM_OF_LOSS_T"].value if "COM_OF_LOSS_T" in table else self.params.offboard_loss_timeout

    @property
    def disarm_delay(self) -> float:
        """COM_DISARM_LAND (PX4) or DISARM_DELAY (ArduCopter), s."""
        return self.param_table["COM_DISARM_LAND" if self.autopilot == "px4" else "DISARM_DELAY"]

    @property
    def hover_thrust(self) -> float:
        """MPC_THR_HOVER (PX4) or MOT_THST_HOVER (ArduCopter)."""
        return self.param_table["MPC_THR_HOVER" if self.autopilot == "px4" else "MOT_THST_HOVER"]

    @property
    def takeoff_altitude(self) -> float:
        """MIS_TAKEOFF_ALT (PX4) or PILOT_TKOFF_ALT / 100 (ArduCopter), m above home."""
        if self.autopilot == "px4":
            return self.param_table["MIS_TAKEOFF_ALT"]
        return self.param_table["PILOT_TKOFF_ALT"] / 100.0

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
        elif mode not in self.guided_modes and mode != "AUTO.TAKEOFF":
            self.airframe.hold()

    def _stream_ok(self, now: float) -> bool:
        """PX4's offboard availability: the last valid setpoint is younger than COM_OF_LOSS_T."""
        return self._last_setpoint is not None and now - self._last_setpoint <= self.offboard_loss_timeout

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
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._param_message(kind, msg)

    def _param_message(self, kind: str, msg: Any) -> None:
        table = self.param_table
        if kind == "PARAM_REQUEST_LIST":
            found = list(table.params)
        elif kind == "PARAM_REQUEST_READ":
            param = table.lookup(param_name(msg.param_id), int(msg.param_index))
            found = [param] if param is not None else []
        else:
            param = table.set(param_name(msg.param_id), float(msg.param_value))
            found = [param] if param is not None else []
            if param is not None:
                self.log(f"t={self.time:.2f} param {param.name} = {param.value:g}")
        for param in found:
            self._send(lambda m, p=param: m.param_value_send(*table.value_message(p)))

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
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._px4_takeoff(msg, state)
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(msg.param1)
            if not self.telemetry.can_send(msg_id):
                return mavlink.MAV_RESULT_DENIED
            self.telemetry.send([msg_id])
            return mavlink.MAV_RESULT_ACCEPTED
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.telemetry.send([message_id("AUTOPILOT_VERSION")])
            return mavlink.MAV_RESULT_ACCEPTED
        if cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            msg_id = int(msg.param1)
            if not self.telemetry.can_send(msg_id):
                return mavlink.MAV_RESULT_DENIED
            streams = self.telemetry.streams
            if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                streams.set_interval(msg_id, float(msg.param2))
            else:
                self._send(lambda m: m.message_interval_send(msg_id, streams.interval_us(msg_id)))
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _px4_takeoff(self, msg: Any, state: FlightState) -> int:
        """PX4 NAV_TAKEOFF: armed on the ground -> AUTO.TAKEOFF to param7 (AMSL) or MIS_TAKEOFF_ALT."""
        if state is not FlightState.LANDED:
            self._text("takeoff denied: " + ("not armed" if not self.armed else "already flying"))
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED if not self.armed else mavlink.MAV_RESULT_DENIED
        home = self.telemetry.home_enu[2]
        if math.isfinite(msg.param7):
            altitude = float(msg.param7) - (ORIGIN_ALT + home)
        else:
            altitude = self.takeoff_altitude
        if altitude < 0.2:
            return mavlink.MAV_RESULT_DENIED
        self._set_mode("AUTO.TAKEOFF", "commanded")
        self.airframe.takeoff(altitude + home - self.airframe.ground_z)
        return mavlink.MAV_RESULT_ACCEPTED

    def _reject(self, what: str) -> None:
        self.rejected.append(what)
        self._text(f"rejected {what}")

    def _accept_setpoint(self, setpoint: Setpoint) -> None:
        self._last_setpoint = self.time
        self.setpoint = setpoint
        self.counters.setpoints += 1

    def _position_target(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        name = "SET_POSITION_TARGET_LOCAL_NED"
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return self._reject(
                f"{name}: coordinate_frame {msg.coordinate_frame}, expected MAV_FRAME_LOCAL_NED"
            )
        pos, vel = mask & PT_POS, mask & PT_VEL
        if pos not in (0, PT_POS) or vel not in (0, PT_VEL) or (mask & PT_ACC) != PT_ACC:
            return self._reject(f"{name}: mixed position/velocity mask or accelerations (mask {mask:#x})")
        if pos and vel:
            return self._reject(f"{name}: neither position nor velocity used (type_mask {mask:#x})")
        used = ([msg.x, msg.y, msg.z] if not pos else []) + ([msg.vx, msg.vy, msg.vz] if not vel else [])
        if not all(math.isfinite(v) for v in used) or not (mask & PT_YAW or math.isfinite(msg.yaw)):
            return self._reject(f"{name}: non-finite values")
        yaw = None if mask & PT_YAW else enu_ned.yaw_ned_to_enu(msg.yaw)
        if pos:
            velocity = enu_ned.ned_to_enu([msg.vx, msg.vy, msg.vz])
            self._accept_setpoint(Setpoint("velocity", velocity=velocity, yaw=yaw))
        else:
            position = enu_ned.ned_to_enu([msg.x, msg.y, msg.z])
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
        roll, pitch, yaw = enu_ned.attitude_from_quaternion_ned(q)
        thrust = msg.thrust / self.hover_thrust * GRAVITY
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

    def send(self, fn: Callable[[Any], None]) -> None:
        """Send one message built by ``fn(mav)`` (dropped while the link is cut)."""
        self._send(fn)

    def heartbeat_fields(self) -> tuple[int, int, int, int, int]:
        """HEARTBEAT (type, autopilot, base_mode, custom_mode, system_status) of the current state."""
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
        return mavlink.MAV_TYPE_QUADROTOR, kind, base, mode, status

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
            lambda: self._ros2_node.close() if self._ros2_node is not None else None,
            self.airframe.close,
        ):
            with contextlib.suppress(Exception):
                closer()
