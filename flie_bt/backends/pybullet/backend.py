"""The PyBullet backend: world, quadrotor, emulated flight controller, NMPC, D455 and pose source wired
behind :class:`flie_bt.platform.Backend`.

Time passes only in :meth:`PybulletBackend.advance`: it steps physics at ``physics_rate`` (240 Hz by
default) and, every ``1 / control_rate`` seconds (0.05 s), runs the position loop
(:mod:`flie_bt.control.position_loop`: reference governor, NMPC, yaw loop, hover-thrust estimator) on the
*estimated* state — or flies an external attitude command (``attitude_source``, the loopback flight
controller's attitude mode) — and hands u = [φ, θ, ψ̇, T] to the flight controller, which runs at the
physics rate on the true attitude (as a PixHawk does on its IMU). Contacts with a structure
(or with the ground while flying) end the flight: FlightState.FAILED, with :attr:`failure` saying what
was hit, where and when. Frames are rendered only when :meth:`frame` is called, at the true camera pose,
and stamped with the pose the vehicle *believes* it had (so drift misplaces the cloud, as on a real MAV).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import os
import shutil
import sys
import tempfile
import time as _time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p

from flie_bt.backends.pybullet.camera import BoxDepth, CameraParams, D455Camera
from flie_bt.backends.pybullet.clearance import Clearance
from flie_bt.backends.pybullet.flight_controller import FlightController, FlightControllerParams
from flie_bt.backends.pybullet.pose import PoseNoiseParams, PoseSource
from flie_bt.backends.pybullet.scene import build_scene, scene_boxes
from flie_bt.backends.pybullet.vehicle import Quadrotor, RigidState, VehicleParams
from flie_bt.backends.pybullet.world import World
from flie_bt.control.nmpc import Nmpc, NmpcParams, NmpcResult, YawController
from flie_bt.control.position_loop import PositionLoop, PositionLoopParams
from flie_bt.faults import FaultInjector, Faults
from flie_bt.perception.camera import optical_pose, rotation_rpy
from flie_bt.platform import (
    BackendError,
    DeferredImage,
    FlightState,
    Reference,
    SensorFrame,
    VehicleState,
)
from flie_bt.quiet import quiet_c_output

GRAVITY = 9.81
CLIMB_OUT = 0.3  # m above the ground: a take-off on an attitude command is airborne (ground contact: a crash)
# m: PyBullet steps the body whenever its bounding sphere is this close to a box (contacts need its solver;
# contact points count from 1 mm, and one 240 Hz step moves the body ~4 mm at 1 m/s)
CONTACT_MARGIN = 0.05
_AIRBORNE = frozenset((FlightState.TAKING_OFF, FlightState.FLYING, FlightState.LANDING))
_NO_FORCE = (0.0, 0.0, 0.0)
_MOTORS_OFF = (0.0, 0.0, 0.0, 0.0)
# An external attitude command for the current estimate: u = [φ, θ, ψ̇, T], or None to fly the position loop.
AttitudeSource = Callable[[VehicleState], tuple[float, float, float, float] | None]


@dataclass(frozen=True)
class SimulationParams:
    """Rates, the reference governor and the take-off / landing behaviour of the simulated vehicle."""

    physics_rate: float = 240.0  # Hz
    control_rate: float = 20.0  # Hz (the NMPC's dt is 1 / control_rate)
    max_speed: float = 0.6  # m/s: the tracked set point moves towards the reference at most this fast
    takeoff_tolerance: float = 0.1  # m: TAKING_OFF -> FLYING within this of the take-off altitude
    land_speed: float = 0.4  # m/s descent set-point speed while LANDING
    yaw_gain: float = 1.5  # 1/s, yaw loop P gain
    yaw_max_rate: float = 0.8  # rad/s
    # Hover-thrust estimation (flie_bt.control.position_loop): without it the NMPC, which has no integral
    # action, leaves a steady altitude offset (4 cm here). Gain in m/s² per m·s, bounded by hover_bias_max.
    hover_gain: float = 1.5
    hover_bias_max: float = 2.0  # m/s²
    solver: str = "rti"  # NMPC solver (see flie_bt.control.nmpc.Nmpc.SOLVERS; rti is its default)
    gui: bool = False
    realtime: bool = False  # pace advance() with the wall clock
    # "tiny": PyBullet's TinyRenderer (CPU, single thread, no system libraries; the default).
    # "egl": PyBullet's EGL plugin (with Mesa's llvmpipe on a machine without a GPU: ~2x faster at
    # 848 x 480 here); falls back to "tiny" when the plugin cannot load. Ignored with gui.
    renderer: str = "tiny"
    # "numpy": the vehicle's rigid body is integrated in Python (flie_bt.backends.pybullet.rigid_body)
    # wherever it is clear of every surface, and stepped by PyBullet near one (contacts: the ground,
    # the blocks); ~9x cheaper a step. "pybullet": PyBullet steps it always (the old path, a baseline).
    physics: str = "numpy"


@dataclass
class BackendStats:
    """Where the simulation's wall time goes, and what the controller did (for telemetry/benchmarks)."""

    physics_steps: int = 0
    physics_time_s: float = 0.0  # wall time in physics + flight controller
    pybullet_steps: int = 0  # physics steps PyBullet took (all of them with physics: pybullet)
    control_steps: int = 0
    nmpc_time_s: float = 0.0  # wall time in NMPC + yaw loop
    nmpc_failures: int = 0  # solves that returned ok=False (a safe command was flown instead)
    nmpc_solve_times: list[float] = field(default_factory=list)
    frames: int = 0
    rgb_frames: int = 0  # frames whose RGB was rasterised (deferred ones: only those read)
    render_time_s: float = 0.0  # wall time capturing frames and rendering deferred RGB
    last_nmpc_status: str = ""


class PybulletBackend:
    """A simulated MAV in a :class:`~flie_bt.backends.pybullet.world.World` (implements ``Backend``)."""

    def __init__(
        self,
        world: World,
        *,
        sim: SimulationParams = SimulationParams(),
        vehicle: VehicleParams = VehicleParams(),  # noqa: B008
        flight_controller: FlightControllerParams = FlightControllerParams(),  # noqa: B008
        camera: CameraParams = CameraParams(),  # noqa: B008
        pose: PoseNoiseParams = PoseNoiseParams(),  # noqa: B008
        nmpc: NmpcParams | None = None,
        seed: int = 0,
        texture_dir: Path | None = None,
        faults: Faults = Faults(),  # noqa: B008
        attitude_source: AttitudeSource | None = None,
    ) -> None:
        """``attitude_source``, asked every control step while taking off or flying, replaces the
        position loop whenever it returns a command (a take-off on it is airborne at ``CLIMB_OUT``)."""
        steps = sim.physics_rate / sim.control_rate
        if sim.physics_rate < 240 or abs(steps - round(steps)) > 1e-9:
            raise BackendError(
                f"physics_rate ({sim.physics_rate:g} Hz) must be >= 240 and a multiple of control_rate "
                f"({sim.control_rate:g} Hz)"
            )
        nmpc_params = nmpc if nmpc is not None else NmpcParams(dt=1.0 / sim.control_rate)
        if abs(nmpc_params.dt - 1.0 / sim.control_rate) > 1e-9:
            raise BackendError(f"the NMPC's dt ({nmpc_params.dt}) must be 1 / control_rate")
        if sim.renderer not in ("tiny", "egl"):
            raise BackendError(f"renderer must be 'tiny' or 'egl', got {sim.renderer!r}")
        if sim.physics not in ("numpy", "pybullet"):
            raise BackendError(f"physics must be 'numpy' or 'pybullet', got {sim.physics!r}")
        if camera.depth_source not in ("geometry", "raster"):
            raise BackendError(
                f"camera depth_source must be 'geometry' or 'raster', got {camera.depth_source!r}"
            )
        self.world = world
        self.sim = sim
        self.seed = seed
        self._dt = 1.0 / sim.physics_rate
        self._steps_per_control = round(steps)
        if sim.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's GUI would print "cannot connect to X server" and end the whole process.
            raise BackendError("the PyBullet GUI needs a display (DISPLAY is not set); run without --gui")
        self.client = p.connect(p.GUI if sim.gui else p.DIRECT)
        if self.client < 0:
            raise BackendError("PyBullet could not open its GUI (is there a display?); run without gui")
        self._closed = False
        self._egl_plugin: int | None = None
        self._own_textures = texture_dir is None
        self._texture_dir = (
            Path(tempfile.mkdtemp(prefix="flie_bt_tex_")) if texture_dir is None else texture_dir
        )
        try:
            p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=self.client)
            p.setTimeStep(self._dt, physicsClientId=self.client)
            if sim.gui:
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
            self.renderer = "tiny"
            if sim.renderer == "egl" and not sim.gui:
                self._egl_plugin = _load_egl(self.client)
                self.renderer = "egl" if self._egl_plugin is not None else "tiny"
            self.bodies = build_scene(self.client, world, self._texture_dir)
            self.vehicle = Quadrotor(self.client, vehicle, gravity=GRAVITY)
            self._numpy = sim.physics == "numpy"
            radius = 0.5 * float(np.linalg.norm(vehicle.body_size))  # the body's bounding sphere
            self._clearance = Clearance(*scene_boxes(world), radius=radius)
            self._free = 0.0  # m the body may move before the clearance is asked again (<= 0: ask now)
            self._pybullet_stale = False  # the numpy integrator has moved the body since PyBullet had it
            self._ground_z = float(world.start.position[2])
            start = world.start.position.copy()
            start[2] = self._ground_z + self.vehicle.half_height + 1e-3
            self.vehicle.reset(start, world.start.yaw)
            self.fc = FlightController(vehicle, flight_controller)
            geometry = BoxDepth(camera, *scene_boxes(world)) if camera.depth_source == "geometry" else None
            self.camera = D455Camera(self.client, camera, seed=seed, geometry=geometry)
            if self.renderer == "egl" or sim.gui:
                self.camera.renderer = p.ER_BULLET_HARDWARE_OPENGL
            self.pose_source = PoseSource(pose, seed=seed + 1)
            self.fault_injector = FaultInjector(faults, run_seed=seed)  # before measure(): pose faults
            self._last_frame: SensorFrame | None = None  # what a stalled camera hands out again
            self.loop = PositionLoop(
                Nmpc(nmpc_params, solver=sim.solver),
                YawController(sim.yaw_gain, sim.yaw_max_rate),
                PositionLoopParams(sim.control_rate, sim.max_speed, sim.hover_gain, sim.hover_bias_max),
            )
            self.loop.idle(start)
            self.attitude_source = attitude_source
            self.stats = BackendStats()
            self.last_nmpc: NmpcResult | None = None  # the last solve (telemetry: ok, solve time, status)
            self.failure: str | None = None
            self._flight_state = FlightState.DISARMED
            self._step_count = 0
            self._pending = 0.0
            self._target: Reference | None = None  # the latest reference (set_reference, takeoff, land)
            self._command = (0.0, 0.0, 0.0, 0.0)  # last u = [φ, θ, ψ̇, T]
            self._touchdown_time = 0.0
            self._wall_start: float | None = None
            self._frame_cache: tuple[int, SensorFrame] | None = None
            self._truth_cache: RigidState | None = self.vehicle.read()
            self._estimate = self.measure()
        except BaseException:
            self.close()  # do not leak the physics client or the textures when building fails
            raise

    # ------------------------------------------------------------------ Backend protocol
    def arm(self) -> None:
        """Arm on the ground (DISARMED -> LANDED); refused after a failure."""
        if self._flight_state is FlightState.FAILED:
            raise BackendError(f"cannot arm: {self.failure}")
        if self._flight_state is FlightState.DISARMED:
            self.fc.reset()
            self._flight_state = FlightState.LANDED

    def takeoff(self, altitude: float) -> None:
        """Climb to ``altitude`` metres above the ground at the take-off point, holding x, y and yaw."""
        if not (math.isfinite(altitude) and altitude > 0):
            raise BackendError(f"take-off altitude must be > 0 m, got {altitude}")
        est = self._estimate
        self.takeoff_to(
            Reference(np.array([est.position[0], est.position[1], self._ground_z + altitude]), est.yaw)
        )

    def takeoff_to(self, reference: Reference) -> None:
        """Take off towards ``reference`` (TAKING_OFF until within ``takeoff_tolerance`` of it); while
        taking off, a new take-off target (a reference through :meth:`set_reference` ends the take-off)."""
        if self._flight_state is FlightState.DISARMED:
            raise BackendError("cannot take off: the vehicle is not armed (call arm() first)")
        if self._flight_state is FlightState.FAILED:
            raise BackendError(f"cannot take off: {self.failure}")
        position = np.asarray(reference.position, dtype=float).reshape(3)
        if not (np.all(np.isfinite(position)) and math.isfinite(reference.yaw)):
            raise BackendError(
                f"take-off target must be finite, got {position.tolist()}, yaw {reference.yaw}"
            )
        if self._flight_state is FlightState.LANDED:
            self.loop.restart(self._estimate.position)
        self._target = Reference(position.copy(), reference.yaw)
        self._flight_state = FlightState.TAKING_OFF

    def land(self) -> None:
        """Descend where the vehicle is; LANDED (motors idle) once it rests on the ground."""
        if self._flight_state in (FlightState.FLYING, FlightState.TAKING_OFF):
            est = self._estimate
            target = np.array([est.position[0], est.position[1], self._ground_z - 0.2])
            self._target = Reference(target, est.yaw)
            self._flight_state = FlightState.LANDING
            self._touchdown_time = 0.0

    def state(self) -> VehicleState:
        """The estimated state (what the pose source measures), with the flight state."""
        est = self._estimate
        return VehicleState(
            est.position.copy(),
            est.yaw,
            self.time(),
            est.velocity.copy(),
            est.roll,
            est.pitch,
            self._flight_state,
            self.loop.failing_since,
        )

    def frame(self) -> SensorFrame | None:
        """Capture a depth + RGB frame now (cached until time moves on).

        With ``depth_source: geometry`` (the default) the depth is ray-cast at once and the RGB is
        deferred: rasterised on the frame's first read of ``rgb``, at the capture's camera pose, with the
        frame faults judged at capture (:meth:`_render_rgb`). With ``raster``, one pass renders both now.
        """
        if self._frame_cache is not None and self._frame_cache[0] == self._step_count:
            return self._frame_cache[1]
        if self.fault_injector.camera_stalled(self.time()):  # no new frame: the last one again (or none yet)
            return self._last_frame
        t0 = _time.perf_counter()
        truth, est = self._truth, self._estimate
        prm = self.camera.params
        mount = np.asarray(prm.mount_translation, dtype=float)
        pitch = math.radians(prm.mount_pitch_deg)
        t_true = optical_pose(truth.position, truth.rotation, mount, pitch)
        t_est = optical_pose(est.position, rotation_rpy(est.roll, est.pitch, est.yaw), mount, pitch)
        now = self.time()
        colour: np.ndarray | DeferredImage | None
        if self.camera.geometry is not None and prm.rgb:
            depth, corrupt_rgb, _ = self.fault_injector.corrupt_frame_deferred(self.camera.depth(t_true), now)
            render = functools.partial(self._render_rgb, t_true, self._step_count, corrupt_rgb)
            colour = DeferredImage(render)
        else:
            self._sync_pybullet()  # the vehicle's own box is in the scene
            with self._quiet():
                depth, rgb = self.camera.render(t_true)
            depth, colour, _ = self.fault_injector.corrupt_frame(depth, rgb, now)  # once per rendered frame
            self.stats.rgb_frames += colour is not None
        frame = SensorFrame(depth, colour, self.camera.intrinsics, t_est, now)
        self._last_frame = frame
        self.stats.frames += 1
        self.stats.render_time_s += _time.perf_counter() - t0
        self._frame_cache = (self._step_count, frame)
        return frame

    def _render_rgb(
        self, t_true: np.ndarray, step: int, corrupt: Callable[[np.ndarray], np.ndarray]
    ) -> np.ndarray:
        """A deferred frame's RGB: rasterised from its camera pose ``t_true`` and corrupted as at capture.

        The world is static; only the vehicle's own box moves, and at capture the camera sits inside it
        (its faces are culled: it is not in the image). Rendered in the step of its capture (as scene
        recognition reads it) the scene is the capture's; later, the box may have flown into the old
        view, so it is made transparent for the pass (which both renderers then skip: measured, as the
        images in tests/test_pybullet_backend.py), touching nothing physics sees.
        """
        if self._closed:
            raise BackendError("a frame's RGB was read after the PyBullet backend closed")
        t0 = _time.perf_counter()
        self._sync_pybullet()  # the vehicle's own box is in the scene (at capture, if this is its step)
        hide = step != self._step_count
        vid, cid = self.vehicle.body, self.client
        colour = p.getVisualShapeData(vid, physicsClientId=cid)[0][7] if hide else None
        if colour is not None:
            p.changeVisualShape(vid, -1, rgbaColor=[*colour[:3], 0.0], physicsClientId=cid)
        try:
            with self._quiet():
                rgb = self.camera.colour(t_true)
        finally:
            if colour is not None:
                p.changeVisualShape(vid, -1, rgbaColor=list(colour), physicsClientId=cid)
        rgb = corrupt(rgb)
        self.stats.rgb_frames += 1
        self.stats.render_time_s += _time.perf_counter() - t0
        return rgb

    def _quiet(self) -> contextlib.AbstractContextManager[object]:
        """The EGL plugin prints its GL vendor on some renders: silence C output around one."""
        return quiet_c_output() if self.renderer == "egl" else contextlib.nullcontext()

    def set_reference(self, reference: Reference) -> None:
        """Fly to and hold ``reference`` (position + yaw). A reference during take-off ends the take-off."""
        if self._flight_state is FlightState.FAILED:
            return  # the mission sees FAILED in state(); nothing to fly
        if self._flight_state in (FlightState.DISARMED, FlightState.LANDED):
            raise BackendError(f"cannot fly to a reference while {self._flight_state.value}: take off first")
        position = np.asarray(reference.position, dtype=float).reshape(3)
        if not (np.all(np.isfinite(position)) and math.isfinite(reference.yaw)):
            raise BackendError(f"reference must be finite, got {position.tolist()}, yaw {reference.yaw}")
        self._target = Reference(position.copy(), math.remainder(float(reference.yaw), 2.0 * math.pi))
        if self._flight_state in (FlightState.TAKING_OFF, FlightState.LANDING):
            self._flight_state = FlightState.FLYING

    def disarm(self) -> None:
        """Motors off, wherever the vehicle is (the flight controller's disarm); a failure stays FAILED."""
        self._target = None
        if self._flight_state is not FlightState.FAILED:
            self._flight_state = FlightState.DISARMED
        self.fc.command(0.0, 0.0, 0.0, 0.0)

    def time(self) -> float:
        """Simulated seconds since the start."""
        return self._step_count * self._dt

    def advance(self, duration: float) -> None:
        """Step physics for ``duration`` simulated seconds, running the control loop every control period."""
        if duration < 0 or not math.isfinite(duration):
            raise BackendError(f"advance() needs a finite duration >= 0, got {duration}")
        self._pending += duration * self.sim.physics_rate
        n = math.floor(self._pending + 1e-6)
        self._pending -= n
        if self.sim.realtime and self._wall_start is None:
            self._wall_start = _time.perf_counter() - self.time()
        self._free = 0.0  # the body may have been put elsewhere (vehicle.reset) since the last call
        for _ in range(n):
            if self._step_count % self._steps_per_control == 0:
                self._control_step()
                if self.sim.gui:
                    self._follow_camera()
            self._physics_step()
        if self.sim.realtime and self._wall_start is not None:
            lag = self._wall_start + self.time() - _time.perf_counter()
            if lag > 0:
                _time.sleep(lag)

    def close(self) -> None:
        """Disconnect from PyBullet and delete generated textures; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(p.error), quiet_c_output():  # p.error: already gone (GUI closed)
            if self._egl_plugin is not None:
                p.unloadPlugin(self._egl_plugin, physicsClientId=self.client)
            p.disconnect(physicsClientId=self.client)
        if self._own_textures:
            shutil.rmtree(self._texture_dir, ignore_errors=True)

    def __enter__(self) -> PybulletBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ extras (metrics, telemetry)
    def true_state(self) -> VehicleState:
        """Ground-truth state for metrics (never for control)."""
        s = self._truth
        roll, pitch, yaw = s.rpy
        return VehicleState(
            s.position.copy(), yaw, self.time(), s.velocity.copy(), roll, pitch, self._flight_state
        )

    def measure(self) -> VehicleState:
        """The pose source's estimate *now* (:meth:`state` is the one of the last control step, up to a
        period old): what a flight controller's estimator streams."""
        s = self._truth
        roll, pitch, yaw = s.rpy
        pos, yaw_est, vel = self.pose_source.estimate(s.position, yaw, s.velocity)
        dp, dyaw = self.fault_injector.pose_offset(self.time())  # mocap noise, drift, jump (once per sample)
        pos, yaw_est = pos + dp, math.remainder(yaw_est + dyaw, 2.0 * math.pi)
        return VehicleState(pos, yaw_est, self.time(), vel, roll, pitch, self._flight_state)

    @property
    def ground_z(self) -> float:
        """Ground height at the start (take-off altitudes are above it)."""
        return self._ground_z

    @property
    def body_rates(self) -> np.ndarray:
        """True body rates (FLU, rad/s), what the flight controller's gyro measures."""
        return self._truth.body_rates.copy()

    @property
    def flight_state(self) -> FlightState:
        """The current flight state."""
        return self._flight_state

    @property
    def target(self) -> Reference | None:
        """The latest reference being flown to (None before take-off)."""
        return self._target

    @property
    def setpoint(self) -> np.ndarray:
        """The governor's current position set point (what the NMPC tracks this step)."""
        return self.loop.setpoint.copy()

    @property
    def command(self) -> tuple[float, float, float, float]:
        """The last u = [φ, θ, ψ̇, T] sent to the flight controller."""
        return self._command

    # ------------------------------------------------------------------ internals
    def _control_step(self) -> None:
        """20 Hz: measure, then the position loop (or the attitude source) commands the flight controller."""
        t0 = _time.perf_counter()
        self.pose_source.advance(1.0 / self.sim.control_rate)
        self._estimate = est = self.measure()
        state = self._flight_state
        if state in (FlightState.DISARMED, FlightState.LANDED, FlightState.FAILED) or self._target is None:
            self._command = (0.0, 0.0, 0.0, 0.0)
            self.fc.command(*self._command)
            self.loop.idle(est.position)  # no controller runs on the ground
            return
        attitude = None
        if self.attitude_source is not None and state in (FlightState.TAKING_OFF, FlightState.FLYING):
            attitude = self.attitude_source(est)
        if attitude is not None:
            self._command = attitude
            self.fc.command(*attitude)
            if state is FlightState.TAKING_OFF and est.position[2] - self._ground_z > CLIMB_OUT:
                self._flight_state = FlightState.FLYING
            return
        target = self._target
        x = np.concatenate([est.position, est.velocity, [est.roll, est.pitch]])
        injected = self.fault_injector.nmpc_fails(self.time())  # the NMPC's own fallback, no solve
        u = self.loop.step(
            x,
            est.yaw,
            target.position,
            target.yaw,
            self.time(),
            speed=self.sim.land_speed if state is FlightState.LANDING else None,
            estimate_hover=state is FlightState.FLYING,
            fail="injected failure" if injected else None,
        )
        self.last_nmpc = result = u.result
        self.stats.control_steps += 1
        self.stats.nmpc_solve_times.append(result.solve_time_s)
        self.stats.last_nmpc_status = result.status
        self.stats.nmpc_failures += int(not result.ok)
        self._command = (u.roll, u.pitch, u.yaw_rate, u.thrust)
        self.fc.command(*self._command)
        reached = float(np.linalg.norm(est.position - target.position)) < self.sim.takeoff_tolerance
        if state is FlightState.TAKING_OFF and reached:
            self._flight_state = FlightState.FLYING
        self.stats.nmpc_time_s += _time.perf_counter() - t0

    @property
    def _truth(self) -> RigidState:
        """The true state after the last physics step (built on demand after a numpy step)."""
        if self._truth_cache is None:
            self._truth_cache = self.vehicle.rigid.state()
        return self._truth_cache

    def _physics_step(self) -> None:
        t0 = _time.perf_counter()
        flying = self._flight_state in _AIRBORNE
        if self._numpy and self._clear():
            self._numpy_step(flying)
        else:
            self._pybullet_step(flying)
        self.stats.physics_steps += 1
        self.stats.physics_time_s += _time.perf_counter() - t0

    def _clear(self) -> bool:
        """True when no surface is within CONTACT_MARGIN of the body: the numpy integrator may step it."""
        rb = self.vehicle.rigid
        vx, vy, vz = rb.velocity
        self._free -= math.sqrt(vx * vx + vy * vy + vz * vz) * self._dt
        if self._free <= 0.0:
            self._free = self._clearance.distance(rb.position) - CONTACT_MARGIN
        return self._free > 0.0

    def _numpy_step(self, flying: bool) -> None:
        """One step of the body in free space: the flight controller and the numpy integrator."""
        rb, dt = self.vehicle.rigid, self._dt
        if flying:
            p_, q_, r_ = rb.rates
            motors = self.fc.motor_commands(*rb.roll_pitch(), p_, q_, r_, dt)
            force = _NO_FORCE
            if self.fault_injector.has_wind:
                wind = self.fault_injector.wind_force(self.time())
                force = (float(wind[0]), float(wind[1]), float(wind[2]))
        else:
            motors, force = _MOTORS_OFF, _NO_FORCE
            self.vehicle.stop_motors()
        self.vehicle.integrate(motors, dt, force)
        self._pybullet_stale = True
        self._truth_cache = None
        self._step_count += 1
        if self._flight_state is FlightState.LANDING:  # no surface within CONTACT_MARGIN: not resting
            self._touchdown_time = 0.0

    def _pybullet_step(self, flying: bool) -> None:
        """One step through PyBullet (always with ``physics: pybullet``; near a surface with numpy)."""
        self._sync_pybullet()
        truth = self._truth
        if flying:
            motors = self.fc.update(truth, self._dt)
        else:
            motors = np.zeros(4)
            self.vehicle.stop_motors()
        self.vehicle.apply(motors, self._dt, truth)
        if flying:  # a gust pushes a flying vehicle (on the ground, friction would hold it anyway)
            wind = self.fault_injector.wind_force(self.time())
            if wind.any():
                p.applyExternalForce(
                    self.vehicle.body,
                    -1,
                    wind.tolist(),
                    truth.position.tolist(),
                    p.WORLD_FRAME,
                    physicsClientId=self.client,
                )
        p.stepSimulation(physicsClientId=self.client)
        self.stats.pybullet_steps += 1
        self._step_count += 1
        self._truth_cache = truth = self.vehicle.read()
        if self._numpy:
            self.vehicle.pull(truth)
        self._check_contacts(p.getContactPoints(bodyA=self.vehicle.body, physicsClientId=self.client))

    def _sync_pybullet(self) -> None:
        """Hand the numpy integrator's state to PyBullet (before it steps, renders or is shown)."""
        if self._pybullet_stale:
            self.vehicle.push()
            self._pybullet_stale = False

    def _check_contacts(self, contacts: list) -> None:
        """Fail on a structure (or ground, while FLYING) contact; count a LANDING vehicle's rest."""
        state = self._flight_state
        ground_contact = False
        for contact in contacts:
            if contact[8] > 1e-3:  # contactDistance > 0 is a near miss, not a touch
                continue
            other = contact[2]
            if other in self.bodies.structure_of:
                if state is not FlightState.FAILED:
                    where = np.round(np.array(contact[6]), 3).tolist()
                    self._fail(f"collision with structure '{self.bodies.structure_of[other]}' at {where}")
                return
            if other == self.bodies.ground:
                ground_contact = True
        if ground_contact and state is FlightState.FLYING:
            self._fail(f"hit the ground at {np.round(self._truth.position, 3).tolist()}")
        elif state is FlightState.LANDING:
            resting = ground_contact and float(np.linalg.norm(self._truth.velocity)) < 0.15
            self._touchdown_time = self._touchdown_time + self._dt if resting else 0.0
            if self._touchdown_time >= 0.2:
                self._flight_state = FlightState.LANDED
                self._target = None
                self.fc.command(0.0, 0.0, 0.0, 0.0)

    def _follow_camera(self) -> None:
        """GUI only: keep the viewer's camera behind the vehicle."""
        self._sync_pybullet()
        _, _, yaw = self._truth.rpy
        p.resetDebugVisualizerCamera(
            cameraDistance=3.0,
            cameraYaw=math.degrees(yaw) - 90.0,
            cameraPitch=-25.0,
            cameraTargetPosition=self._truth.position.tolist(),
            physicsClientId=self.client,
        )

    def _fail(self, reason: str) -> None:
        self.failure = f"{reason} (t = {self.time():.2f} s)"
        self._flight_state = FlightState.FAILED
        self.fc.command(0.0, 0.0, 0.0, 0.0)
        self.vehicle.stop_motors()


def _load_egl(client: int) -> int | None:
    """Load PyBullet's EGL renderer plugin into ``client``; None (and a warning) when it cannot."""
    spec = importlib.util.find_spec("eglRenderer")
    plugin = -1
    if spec is not None and spec.origin is not None:
        with contextlib.suppress(p.error), quiet_c_output():
            plugin = p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=client)
    if plugin < 0:
        warnings.warn("PyBullet's EGL renderer is not available here; using TinyRenderer", stacklevel=3)
        return None
    return plugin
