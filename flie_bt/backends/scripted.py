"""A scripted, deterministic test backend: a kinematic vehicle in a world of analytic boxes.

Behaviours are tested against geometry, not canned numbers: :meth:`ScriptedBackend.frame` ray-casts the
boxes (and optionally a ground plane) for every pixel of a small pinhole camera, giving a z-depth image
and a procedurally textured RGB image (a random colour per 10 cm cell of each face, seeded, so ORB finds
corners and a revisited face looks the same). The vehicle moves straight toward its reference at a bounded
speed and turns at a bounded yaw rate: no dynamics, no controller, no noise unless asked for.

It implements :class:`flie_bt.platform.Backend`; time passes only through :meth:`advance`. For
tests it also records what happened (references sent, frames rendered, minimum clearance to the boxes)
and can inject faults (frames unavailable, a method raising :class:`BackendError`).

Example::

    world = World(boxes=[Box(center=(3, 0, 1.5), size=(1, 1, 3))])
    backend = ScriptedBackend(world, start=(0, 0, 1), flying=True)
    frame = backend.frame()            # depth (H, W) float32, rgb (H, W, 3) uint8
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.config.backends import BackendSchema, BackendType
from flie_bt.config.errors import Mark, MissionError
from flie_bt.config.fields import Field, check_fields, value_mark
from flie_bt.perception.camera import CameraIntrinsics, optical_pose, rotation_rpy
from flie_bt.platform import (
    BackendError,
    FlightState,
    Reference,
    SensorFrame,
    VehicleState,
)
from flie_bt.ros2.params import Ros2Params

SKY_RGB = (170, 200, 235)
GROUND_RGB = (110, 110, 100)


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _times_transpose(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v @ m.T`` for (N, 3) ``v`` and a 3x3 ``m``, without BLAS: a tall-thin matmul through a threaded
    BLAS is ~10x slower than three broadcast multiply-adds on a busy machine."""
    return v[:, 0:1] * m[:, 0] + v[:, 1:2] * m[:, 1] + v[:, 2:3] * m[:, 2]


@dataclass(frozen=True)
class Box:
    """A solid box: ``center`` (m, world), full ``size`` (m) along its own axes, ``yaw`` (rad) about +z.

    ``texture`` seeds the face colours (two boxes with the same seed look alike).
    """

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    texture: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", tuple(float(v) for v in self.center))
        object.__setattr__(self, "size", tuple(float(v) for v in self.size))
        if len(self.center) != 3 or len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"a box needs a 3-vector centre and a positive 3-vector size, got {self}")

    @property
    def half(self) -> np.ndarray:
        """Half extents (3,)."""
        return np.asarray(self.size) / 2.0

    @property
    def top(self) -> float:
        """Height of the top face (m)."""
        return self.center[2] + self.size[2] / 2.0

    def distance(self, point: np.ndarray) -> float:
        """Signed distance (m) from ``point`` to the box surface (negative inside)."""
        local = _rz(self.yaw).T @ (np.asarray(point, dtype=float) - np.asarray(self.center))
        q = np.abs(local) - self.half
        outside = float(np.linalg.norm(np.maximum(q, 0.0)))
        inside = float(min(np.max(q), 0.0))
        return outside + inside


@dataclass(frozen=True)
class World:
    """What the scripted camera can see: boxes and, optionally, the ground plane z = 0."""

    boxes: tuple[Box, ...] = ()
    ground: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "boxes", tuple(self.boxes))

    def clearance(self, point: np.ndarray) -> float:
        """Distance (m) from ``point`` to the nearest box (inf with no boxes)."""
        return min((b.distance(point) for b in self.boxes), default=math.inf)

    def raycast(
        self, origin: np.ndarray, directions: np.ndarray, max_t: float = math.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """Ray parameter of the first hit and an RGB colour per ray.

        ``directions`` (N, 3) need not be unit: the returned ``t`` (N,) is in units of each direction's
        length (so directions with optical z = 1 give z-depth). Misses get ``inf`` and the sky colour.
        """
        origin = np.asarray(origin, dtype=float)
        n = directions.shape[0]
        best = np.full(n, np.inf)
        colour = np.empty((n, 3), dtype=np.uint8)
        colour[:] = SKY_RGB
        for index, box in enumerate(self.boxes):
            r = _rz(box.yaw)
            o = r.T @ (origin - np.asarray(box.center))
            d = _times_transpose(directions, r.T)  # rows: R^T d
            half = box.half
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / d
                t1 = (-half - o) * inv
                t2 = (half - o) * inv
            lo = np.minimum(t1, t2)
            hi = np.maximum(t1, t2)
            lo = np.where(np.isnan(lo), -np.inf, lo)
            hi = np.where(np.isnan(hi), np.inf, hi)
            t_near = lo.max(axis=1)
            t_far = hi.min(axis=1)
            hit = (t_far >= t_near) & (t_near > 1e-9) & (t_near < best) & (t_near <= max_t)
            if not np.any(hit):
                continue
            idx = np.nonzero(hit)[0]
            t = t_near[idx]
            axis = lo[idx].argmax(axis=1)
            q = o + d[idx] * t[:, None] + half  # in [0, size] on each axis
            sign = (d[idx, axis] < 0).astype(np.int64)  # which of the two faces along the axis
            u_axis = (axis + 1) % 3
            v_axis = (axis + 2) % 3
            rows = np.arange(idx.size)
            u = q[rows, u_axis]
            v = q[rows, v_axis]
            face = axis * 2 + sign
            colour[idx] = _texture(box.texture * 7 + index * 131, face, u, v, 0.1)
            best[idx] = t
        if self.ground:
            dz = directions[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                tg = -origin[2] / dz
            hit = (dz < 0) & (tg > 1e-9) & (tg < best) & (tg <= max_t)
            if np.any(hit):
                idx = np.nonzero(hit)[0]
                colour[idx] = GROUND_RGB  # plain: a repeating pattern would fake scene revisits
                best[idx] = tg[idx]
        return best, colour


def _hash(seed: int, face: np.ndarray, iu: np.ndarray, iv: np.ndarray) -> np.ndarray:
    h = (iu * 73856093) ^ (iv * 19349663) ^ (face * 83492791) ^ (seed * 2654435761)
    h = h & 0xFFFFFFFF
    h = (h ^ (h >> 13)) * 0x5BD1E995 & 0xFFFFFFFF
    return h ^ (h >> 15)


def _texture(seed: int, face: np.ndarray, u: np.ndarray, v: np.ndarray, cell: float) -> np.ndarray:
    """A deterministic multi-scale random texture: colour cells of 3, 1 and 1/3 ``cell`` superimposed.

    Several scales make each patch distinctive for ORB (a single-scale checker of random squares makes
    every corner look alike and fakes revisits).
    """
    total = np.zeros((u.shape[0], 3))
    for level, (size, weight) in enumerate(((cell * 3.0, 0.45), (cell, 0.35), (cell / 3.0, 0.2))):
        h = _hash(
            seed + 101 * level, face, np.floor(u / size).astype(np.int64), np.floor(v / size).astype(np.int64)
        )
        rgb = np.stack([(h >> 0) & 0xFF, (h >> 8) & 0xFF, (h >> 16) & 0xFF], axis=1)
        total += weight * rgb
    return total.astype(np.uint8)


@dataclass
class Faults:
    """Faults a test can switch on: ``no_frames`` makes frame() return None; ``blank_frames`` is a count
    of coming frames whose depth is all invalid (a sensor dropout: the structure seems lost);
    ``raise_on`` names methods (e.g. ``{"set_reference"}``) that raise :class:`BackendError`."""

    no_frames: bool = False
    blank_frames: int = 0
    raise_on: set[str] = field(default_factory=set)


class ScriptedBackend:
    """Kinematic vehicle + ray-cast camera implementing the Backend protocol.

    Args:
        world: the boxes to see and avoid.
        intrinsics: camera model (default 320 x 200 px with the D455's 86 x 57 deg FOV: small, fast).
        start: initial position (m); on the ground unless ``flying``.
        start_yaw: initial yaw (rad).
        flying: start hovering at ``start`` (FLYING) instead of DISARMED on the ground.
        max_speed: m/s toward the reference (straight line).
        max_yaw_rate: rad/s toward the reference yaw (shortest way).
        climb_speed: m/s during take-off and landing.
        step: s, integration step of :meth:`advance` (clearance is checked every step).
        radius: m, the vehicle's collision radius: closer than this to a box is a crash (FAILED).
        max_depth: m, farther returns are invalid (0) like a real depth camera's range limit.
        min_depth: m, nearer returns are invalid (0) (the D455 drops out below ~0.4 m).
        depth_noise: σ = depth_noise · z² of Gaussian depth noise (m), 0 for none.
        drift: (3,) m/s, slow drift of the *estimated* position (state() and the camera pose) against
            the truth, to test map-free robustness; the world is rendered from the true pose.
        seed: seeds the noise generator.
    """

    def __init__(
        self,
        world: World | Iterable[Box] = (),
        intrinsics: CameraIntrinsics | None = None,
        start: Sequence[float] = (0.0, 0.0, 0.0),
        start_yaw: float = 0.0,
        flying: bool = False,
        max_speed: float = 1.0,
        max_yaw_rate: float = 1.0,
        climb_speed: float = 0.5,
        step: float = 0.05,
        radius: float = 0.15,
        max_depth: float = 10.0,
        min_depth: float = 0.4,
        depth_noise: float = 0.0,
        drift: Sequence[float] = (0.0, 0.0, 0.0),
        seed: int = 0,
    ) -> None:
        self.world = world if isinstance(world, World) else World(boxes=tuple(world))
        self.intrinsics = intrinsics or CameraIntrinsics.from_fov(320, 200, 86.0, 57.0)
        self.max_speed = float(max_speed)
        self.max_yaw_rate = float(max_yaw_rate)
        self.climb_speed = float(climb_speed)
        self.step = float(step)
        self.radius = float(radius)
        self.max_depth = float(max_depth)
        self.min_depth = float(min_depth)
        self.depth_noise = float(depth_noise)
        self.drift = np.asarray(drift, dtype=float)
        self.rng = np.random.default_rng(seed)
        self.faults = Faults()
        self._t = 0.0
        self._p = np.asarray(start, dtype=float).copy()
        self._yaw = float(wrap_angle(float(start_yaw)))
        self._v = np.zeros(3)
        self._state = FlightState.FLYING if flying else FlightState.DISARMED
        self._ref_p = self._p.copy()  # true-frame target (take-off, landing, hold)
        self._ref_est: np.ndarray | None = None  # estimated-frame target of set_reference
        self._ref_yaw = self._yaw
        self.references: list[Reference] = []
        self.frames_rendered = 0
        self.min_clearance = self.world.clearance(self._p)
        self.path_length = 0.0
        self.closed = False
        # Ray directions in the optical frame with z = 1 (so the ray parameter is z-depth).
        k = self.intrinsics
        us, vs = np.meshgrid(np.arange(k.width, dtype=float), np.arange(k.height, dtype=float))
        self._rays_optical = np.stack(
            [(us - k.cx) / k.fx, (vs - k.cy) / k.fy, np.ones_like(us)], axis=-1
        ).reshape(-1, 3)

    # -- Backend protocol --------------------------------------------------------------------------
    def _fail_if_faulted_or_closed(self, method: str) -> None:
        """BackendError when a scripted fault makes ``method`` fail, or the backend is closed."""
        if method in self.faults.raise_on:
            raise BackendError(f"scripted fault: {method} failed")
        if self.closed:
            raise BackendError("backend closed")

    def arm(self) -> None:
        """DISARMED -> LANDED (armed on the ground)."""
        self._fail_if_faulted_or_closed("arm")
        if self._state == FlightState.DISARMED:
            self._state = FlightState.LANDED

    def takeoff(self, altitude: float) -> None:
        """Climb vertically to ``altitude`` at ``climb_speed``; FLYING when there."""
        self._fail_if_faulted_or_closed("takeoff")
        if self._state == FlightState.DISARMED:
            raise BackendError("cannot take off: not armed")
        if self._state in (FlightState.FLYING, FlightState.TAKING_OFF):
            return
        if self._state == FlightState.FAILED:
            raise BackendError("vehicle failed")
        self._state = FlightState.TAKING_OFF
        self._ref_p = np.array([self._p[0], self._p[1], float(altitude)])
        self._ref_est = None
        self._ref_yaw = self._yaw

    def land(self) -> None:
        """Descend vertically to the ground at ``climb_speed``; LANDED when there."""
        self._fail_if_faulted_or_closed("land")
        if self._state in (FlightState.FLYING, FlightState.TAKING_OFF):
            self._state = FlightState.LANDING
            self._ref_p = np.array([self._p[0], self._p[1], 0.0])
            self._ref_est = None

    def state(self) -> VehicleState:
        """The estimated state (true state plus ``drift`` · t)."""
        self._fail_if_faulted_or_closed("state")
        return VehicleState(
            position=self._p + self.drift * self._t,
            yaw=self._yaw,
            stamp=self._t,
            velocity=self._v.copy(),
            flight_state=self._state,
        )

    def true_state(self) -> VehicleState:
        """The true state (without ``drift``), for metrics."""
        return VehicleState(
            position=self._p.copy(),
            yaw=self._yaw,
            stamp=self._t,
            velocity=self._v.copy(),
            flight_state=self._state,
        )

    def frame(self) -> SensorFrame | None:
        """Render a depth + RGB frame from the current pose (None when ``faults.no_frames``)."""
        self._fail_if_faulted_or_closed("frame")
        if self.faults.no_frames:
            return None
        self.frames_rendered += 1
        k = self.intrinsics
        r_body = rotation_rpy(0.0, 0.0, self._yaw)
        t_true = optical_pose(self._p, r_body)
        dirs = _times_transpose(self._rays_optical, t_true[:3, :3])
        depth, rgb = self.world.raycast(t_true[:3, 3], dirs, max_t=self.max_depth)
        if self.depth_noise > 0:
            finite = np.isfinite(depth)
            depth[finite] += self.rng.normal(0.0, 1.0, finite.sum()) * self.depth_noise * depth[finite] ** 2
        depth[~np.isfinite(depth) | (depth < self.min_depth) | (depth > self.max_depth)] = 0.0
        if self.faults.blank_frames > 0:
            self.faults.blank_frames -= 1
            depth[:] = 0.0
        t_est = optical_pose(self._p + self.drift * self._t, r_body)
        return SensorFrame(
            depth=depth.reshape(k.height, k.width).astype(np.float32),
            colour=rgb.reshape(k.height, k.width, 3),
            intrinsics=k,
            T_world_optical=t_est,
            stamp=self._t,
        )

    def set_reference(self, reference: Reference) -> None:
        """Fly to ``reference``, tracked in the estimated (drifting) frame; only while flying."""
        self._fail_if_faulted_or_closed("set_reference")
        if self._state not in (FlightState.FLYING, FlightState.TAKING_OFF):
            raise BackendError(f"cannot fly to a reference while {self._state.value}")
        self._state = FlightState.FLYING
        self.references.append(reference)
        self._ref_est = np.asarray(reference.position, dtype=float).copy()
        self._ref_yaw = float(wrap_angle(float(reference.yaw)))

    def time(self) -> float:
        """Simulated seconds since construction."""
        return self._t

    def advance(self, duration: float) -> None:
        """Move toward the reference for ``duration`` seconds in steps of ``step``."""
        self._fail_if_faulted_or_closed("advance")
        remaining = float(duration)
        while remaining > 1e-12:
            dt = min(self.step, remaining)
            self._integrate(dt)
            remaining -= dt

    def close(self) -> None:
        """Mark closed (further calls raise); safe to call twice."""
        self.closed = True

    # -- internals ---------------------------------------------------------------------------------
    def _integrate(self, dt: float) -> None:
        self._t += dt
        state = self._state
        if state in (FlightState.DISARMED, FlightState.LANDED, FlightState.FAILED):
            self._v = np.zeros(3)
            return
        speed = self.climb_speed if state in (FlightState.TAKING_OFF, FlightState.LANDING) else self.max_speed
        if self._ref_est is not None:  # the controller tracks the reference in the (drifting) estimate
            self._ref_p = self._ref_est - self.drift * self._t
        offset = self._ref_p - self._p
        dist = float(np.linalg.norm(offset))
        move = min(dist, speed * dt)
        delta = offset / dist * move if dist > 1e-12 else np.zeros(3)
        self._p = self._p + delta
        self._v = delta / dt
        self.path_length += move
        dyaw = float(wrap_angle(self._ref_yaw - self._yaw))
        turn = float(np.clip(dyaw, -self.max_yaw_rate * dt, self.max_yaw_rate * dt))
        self._yaw = float(wrap_angle(self._yaw + turn))
        clearance = self.world.clearance(self._p)
        self.min_clearance = min(self.min_clearance, clearance)
        if clearance < self.radius:
            self._state = FlightState.FAILED
            self._v = np.zeros(3)
            return
        if state == FlightState.TAKING_OFF and move >= dist - 1e-9:
            self._state = FlightState.FLYING
        elif state == FlightState.LANDING and self._p[2] <= 1e-6:
            self._p[2] = 0.0
            self._state = FlightState.LANDED

    @property
    def true_position(self) -> np.ndarray:
        """The true (undrifted) position, for assertions."""
        return self._p.copy()


# ---------------------------------------------------------------------------- the ``type: scripted`` section
BOX_FIELDS = (
    Field("center", list, unit="m", length=3, doc="box centre, world"),
    Field("size", list, unit="m", length=3, doc="full extents along the box's axes"),
    Field("yaw", float, 0.0, "rad", -2 * math.pi, 2 * math.pi),
    Field("texture", int, 0, minimum=0, doc="seed of the face colours"),
)
#: The ``backend:`` keys of ``type: scripted`` (besides the run loop's) and the mission's vehicle/camera.
SCRIPTED_FIELDS = (
    Field("boxes", list, [], doc="the world: [{center: [x,y,z], size: [sx,sy,sz], yaw: rad, texture: int}]"),
    Field("ground", bool, True, doc="the camera sees the ground plane z = 0"),
    Field("start_position", list, [0.0, 0.0, 0.0], "m", length=3),
    Field("start_yaw", float, 0.0, "rad", -math.pi, math.pi),
    Field("flying", bool, False, doc="start hovering at start_position instead of disarmed on the ground"),
    Field("climb_speed", float, 0.5, "m/s", 0.01, 20.0),
    Field("step", float, 0.05, "s", 1e-4, 1.0, doc="integration step of advance()"),
    Field("drift", list, [0.0, 0.0, 0.0], "m/s", length=3, doc="drift of the estimated position"),
)
VEHICLE_FIELDS = (
    Field("max_speed", float, 1.0, "m/s", 0.01, 50.0),
    Field("max_yaw_rate", float, 1.0, "rad/s", 0.01, 20.0),
    Field("radius", float, 0.15, "m", 0.01, 5.0, doc="closer than this to a box is a crash"),
)
CAMERA_FIELDS = (
    Field("width", int, 160, "px", 1, 4000),
    Field("height", int, 100, "px", 1, 4000),
    Field("hfov_deg", float, 86.0, "deg", 1.0, 179.0),
    Field("vfov_deg", float, 57.0, "deg", 1.0, 179.0),
    Field("min_depth", float, 0.4, "m", 0.0, 100.0, doc="nearer returns are invalid"),
    Field("far", float, 10.0, "m", 0.01, 1000.0, doc="farther returns are invalid"),
    Field("noise", float, 0.0, "1/m", 0.0, 1.0, doc="depth noise sigma = noise * Z^2"),
)


def _schema() -> BackendSchema:
    sections = {"ros2": Ros2Params}  # mission out on ROS 2 (flie_bt.ros2.hook)
    return BackendSchema.of(SCRIPTED_FIELDS, sections, vehicle=VEHICLE_FIELDS, camera=CAMERA_FIELDS)


def _check_boxes(checked: dict, raw: Any, mark: Mark, base_dir: Path, errors: list[MissionError]) -> None:
    """Each box of ``boxes`` against :data:`BOX_FIELDS`, with a positive size."""
    boxes = raw.get("boxes")
    if not isinstance(boxes, list):
        return
    bmark = value_mark(raw, "boxes", mark)
    for i, box in enumerate(boxes):
        item_mark = getattr(box, "mark", bmark)
        path = f"backend.boxes[{i}]"
        size = check_fields(box, BOX_FIELDS, path, item_mark, errors).get("size")
        if size is not None and min(size) <= 0:
            smark = value_mark(box, "size", item_mark)
            errors.append(MissionError(f"bad box size {size}", smark, f"{path}.size", "> 0 m"))


def _defaults(fields: tuple[Field, ...], given: dict[str, Any]) -> dict[str, Any]:
    return {**{f.name: f.default for f in fields}, **given}


def backend_factory(config: Any) -> ScriptedBackend:
    """The ``type: scripted`` factory: the checked sections of a flie_bt.mission_run.BackendConfig,
    defaults filled from the fields above."""
    opts = _defaults(SCRIPTED_FIELDS, config.options)
    cam, veh = _defaults(CAMERA_FIELDS, config.camera), _defaults(VEHICLE_FIELDS, config.vehicle)
    world = World(boxes=tuple(Box(**box) for box in opts["boxes"]), ground=bool(opts["ground"]))
    intrinsics = CameraIntrinsics.from_fov(
        int(cam["width"]), int(cam["height"]), float(cam["hfov_deg"]), float(cam["vfov_deg"])
    )
    return ScriptedBackend(
        world,
        intrinsics=intrinsics,
        start=tuple(opts["start_position"]),
        start_yaw=float(opts["start_yaw"]),
        flying=bool(opts["flying"]),
        max_speed=float(veh["max_speed"]),
        max_yaw_rate=float(veh["max_yaw_rate"]),
        climb_speed=float(opts["climb_speed"]),
        step=float(opts["step"]),
        radius=float(veh["radius"]),
        max_depth=float(cam["far"]),
        min_depth=float(cam["min_depth"]),
        depth_noise=float(cam["noise"]),
        drift=tuple(opts["drift"]),
        seed=config.seed,
    )


BACKEND = BackendType("scripted", _schema, backend_factory, _check_boxes)
