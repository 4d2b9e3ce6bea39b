"""Fault models for the simulation: what a field run meets (noisy depth, drifting motion capture, wind,
a failing controller), as seeded, switch-off-able injectors.

A mission's ``faults:`` section (docs/faults.md) lists the faults to inject; each one is off unless it is
listed, each has its own random stream (seeded from the fault's ``seed`` or from the run's seed and the
fault's name), and each is active in a time window ``[start, start + duration)`` of backend time. The
module is pure (numpy and OpenCV, no backend, no files): a backend calls the injectors at the right
places (:class:`FaultInjector` gathers them) and telemetry reads the :class:`FaultEvent` log to mark
when each fault fired.

Injectors and their one method each:

======================  ===================================================  ==========================
fault (YAML name)       what it does                                         method
======================  ===================================================  ==========================
``depth_noise``         extra Gaussian depth noise, σ = scale · Z²           ``corrupt_frame``
``depth_dropout``       a fraction of the pixels invalid (0)                 ``corrupt_frame``
``bad_frames``          whole frames empty (0) or NaN, with a probability    ``corrupt_frame``
``rgb_degrade``         RGB blurred and/or darkened (ORB finds little)       ``corrupt_frame``
``camera_stall``        the camera delivers no new frame for a while         ``stalled``
``mocap_noise``         white position / yaw noise on the pose estimate      ``pose_offset``
``mocap_drift``         a slow drift of the estimate (m/min, deg/min)        ``pose_offset``
``mocap_jump``          a sudden offset of the estimate at a given time      ``pose_offset``
``wind_gust``           an external force on the vehicle (N, world frame)    ``wind_force``
``nmpc_failure``        a fraction of the NMPC solves fail                   ``nmpc_fails``
======================  ===================================================  ==========================
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

INF = math.inf


def _p(
    default: Any,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    doc: str = "",
    choices: tuple[Any, ...] | None = None,
) -> Any:
    """A dataclass field with the bounds the mission loader checks (flie_bt.trees.schema reads them)."""
    meta = {"unit": unit, "minimum": minimum, "maximum": maximum, "doc": doc, "choices": choices}
    return field(default=default, metadata=meta)


# ------------------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class FaultParams:
    """What every fault has: a switch, an active window of backend time, and an optional seed."""

    name: ClassVar[str] = ""
    enabled: bool = _p(True, doc="false keeps the entry but injects nothing")
    start: float = _p(0.0, "s", 0.0, doc="backend time the fault starts")
    duration: float = _p(INF, "s", 0.0, doc="how long it lasts (default: to the end of the run)")
    seed: int = _p(-1, "", -1, doc="random seed of this fault (-1: derived from the run's seed and the name)")

    def active(self, t: float) -> bool:
        """True while the fault is switched on and ``t`` is inside its window."""
        return self.enabled and self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class DepthNoise(FaultParams):
    """Extra zero-mean depth noise growing with Z² like the D455's own (σ = scale · Z²)."""

    name: ClassVar[str] = "depth_noise"
    scale: float = _p(0.0, "1/m", 0.0, 1.0, "σ(Z) = scale · Z² (the camera's own model uses 0.005)")


@dataclass(frozen=True)
class DepthDropout(FaultParams):
    """A random fraction of the depth pixels of every frame becomes invalid (0)."""

    name: ClassVar[str] = "depth_dropout"
    fraction: float = _p(0.0, "", 0.0, 1.0, "fraction of pixels dropped per frame")


@dataclass(frozen=True)
class BadFrames(FaultParams):
    """With a probability per frame, the whole depth image is empty (all 0) or all NaN."""

    name: ClassVar[str] = "bad_frames"
    probability: float = _p(0.0, "", 0.0, 1.0, "chance that a frame is bad")
    kind: str = _p(
        "empty",
        doc="empty (all 0), nan (all NaN) or mixed (either, at random)",
        choices=("empty", "nan", "mixed"),
    )


@dataclass(frozen=True)
class RgbDegrade(FaultParams):
    """The RGB image blurred (Gaussian, σ in pixels) and/or darkened (ORB then finds few features)."""

    name: ClassVar[str] = "rgb_degrade"
    blur: float = _p(0.0, "px", 0.0, 100.0, "Gaussian blur σ")
    darkness: float = _p(0.0, "", 0.0, 1.0, "0: unchanged, 1: black (the image is scaled by 1 - darkness)")


@dataclass(frozen=True)
class CameraStall(FaultParams):
    """The camera stops delivering new frames during ``[start, start + duration)``."""

    name: ClassVar[str] = "camera_stall"
    duration: float = _p(0.0, "s", 0.0, doc="how long the camera is stalled")


@dataclass(frozen=True)
class MocapNoise(FaultParams):
    """White noise on the pose estimate, per sample."""

    name: ClassVar[str] = "mocap_noise"
    position: float = _p(0.0, "m", 0.0, 10.0, "σ per axis")
    yaw_deg: float = _p(0.0, "deg", 0.0, 180.0, "σ of the yaw")


@dataclass(frozen=True)
class MocapDrift(FaultParams):
    """A bias of the pose estimate growing linearly inside the window and kept after it (what a
    map-free planner must survive)."""

    name: ClassVar[str] = "mocap_drift"
    rate: float = _p(0.0, "m/min", 0.0, 60.0, "drift speed of the position estimate")
    direction: tuple[float, float, float] = _p(
        (1.0, 0.0, 0.0), doc="world direction of the drift (normalised)"
    )
    yaw_rate: float = _p(0.0, "deg/min", -3600.0, 3600.0, "drift of the yaw estimate")


@dataclass(frozen=True)
class MocapJump(FaultParams):
    """At ``start`` the pose estimate jumps by ``offset`` (and ``yaw_deg``); it jumps back at the end of
    the window (a relocalisation; the default window never ends)."""

    name: ClassVar[str] = "mocap_jump"
    offset: tuple[float, float, float] = _p((0.0, 0.0, 0.0), "m", doc="position jump, world frame")
    yaw_deg: float = _p(0.0, "deg", -180.0, 180.0, "yaw jump")


@dataclass(frozen=True)
class WindGust(FaultParams):
    """A force on the vehicle's centre of mass, world frame, during ``[start, start + duration)``."""

    name: ClassVar[str] = "wind_gust"
    force: tuple[float, float, float] = _p((0.0, 0.0, 0.0), "N", doc="force on the vehicle, world frame")
    duration: float = _p(0.0, "s", 0.0, doc="how long the gust blows")
    turbulence: float = _p(0.0, "N", 0.0, 100.0, "σ of a white force added per call while it blows")


@dataclass(frozen=True)
class NmpcFailure(FaultParams):
    """A fraction of the NMPC solves fail (the backend then flies the safe hover command)."""

    name: ClassVar[str] = "nmpc_failure"
    fraction: float = _p(0.0, "", 0.0, 1.0, "chance that a solve fails")


FAULT_TYPES: dict[str, type[FaultParams]] = {
    cls.name: cls
    for cls in (
        DepthNoise,
        DepthDropout,
        BadFrames,
        RgbDegrade,
        CameraStall,
        MocapNoise,
        MocapDrift,
        MocapJump,
        WindGust,
        NmpcFailure,
    )
}
"""YAML name -> parameter class, in the order the injectors are applied."""


# ------------------------------------------------------------------------------------------ injectors
@dataclass(frozen=True)
class FaultEvent:
    """One thing a fault did, for telemetry: ``what`` is "start", "end" or "fired" (with ``detail``)."""

    time: float
    fault: str
    what: str
    detail: str = ""


def derived_seed(run_seed: int, name: str) -> int:
    """A fault's own seed from the run's: stable across runs and Python versions (crc32, not hash())."""
    return (int(run_seed) * 1_000_003 + zlib.crc32(name.encode())) % 2**63


class Injector:
    """One fault's state: its parameters, its own random stream and its event log.

    ``events`` records the start and end of the active window (as they are observed) and every discrete
    firing (a bad frame, a failed solve, the jump); ``fired`` counts the calls that changed something.
    """

    def __init__(self, params: FaultParams, run_seed: int = 0) -> None:
        self.params = params
        seed = params.seed if params.seed >= 0 else derived_seed(run_seed, params.name)
        self.rng = np.random.default_rng(seed)
        self.events: list[FaultEvent] = []
        self.fired = 0
        self._was_active = False

    @property
    def name(self) -> str:
        """The fault's YAML name."""
        return self.params.name

    def active(self, t: float) -> bool:
        """Whether the fault acts at ``t``; logs the window's start and end when they are crossed."""
        now = self.params.active(t)
        if now != self._was_active:
            self.events.append(FaultEvent(t, self.name, "start" if now else "end"))
            self._was_active = now
        return now

    def fire(self, t: float, detail: str = "") -> None:
        """Record one discrete firing."""
        self.fired += 1
        self.events.append(FaultEvent(t, self.name, "fired", detail))


class FrameInjector(Injector):
    """depth_noise, depth_dropout, bad_frames, rgb_degrade: ``corrupt_frame(depth, rgb, t)``."""

    def corrupt_frame(
        self, depth: np.ndarray, rgb: np.ndarray | None, t: float
    ) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """(depth, rgb, fired): copies when something changed, the inputs themselves otherwise."""
        if not self.active(t):
            return depth, rgb, False
        prm = self.params
        if isinstance(prm, DepthNoise):
            if prm.scale <= 0:
                return depth, rgb, False
            out = depth.astype(np.float32, copy=True)
            valid = np.isfinite(out) & (out > 0)
            z = out[valid]
            out[valid] = z + self.rng.normal(0.0, 1.0, z.shape).astype(np.float32) * prm.scale * z * z
            out[valid & (out <= 0)] = 0.0  # noise never makes a return behind the camera
            self.fired += 1
            return out, rgb, True
        if isinstance(prm, DepthDropout):
            if prm.fraction <= 0:
                return depth, rgb, False
            out = depth.astype(np.float32, copy=True)
            out[self.rng.random(out.shape) < prm.fraction] = 0.0
            self.fired += 1
            return out, rgb, True
        if isinstance(prm, BadFrames):
            if self.rng.random() >= prm.probability:
                return depth, rgb, False
            kind = prm.kind if prm.kind != "mixed" else ("empty", "nan")[int(self.rng.integers(2))]
            out = np.full(depth.shape, 0.0 if kind == "empty" else np.nan, dtype=np.float32)
            self.fire(t, kind)
            return out, rgb, True
        if isinstance(prm, RgbDegrade):
            degrade = self.rgb_fault(t) if rgb is not None else None
            if rgb is None or degrade is None:
                return depth, rgb, False
            return depth, degrade_rgb(rgb, degrade), True
        raise TypeError(f"{prm.name} is not a frame fault")  # pragma: no cover

    def rgb_fault(self, t: float) -> RgbDegrade | None:
        """For a frame whose RGB is rendered later: the degradation to apply to it then (None: none),
        judged now, at the frame's time ``t`` (and counted now, as :meth:`corrupt_frame` counts it)."""
        prm = self.params
        if not isinstance(prm, RgbDegrade) or not self.active(t) or (prm.blur <= 0 and prm.darkness <= 0):
            return None
        self.fired += 1
        return prm


def degrade_rgb(rgb: np.ndarray, prm: RgbDegrade) -> np.ndarray:
    """``rgb`` blurred and darkened by ``prm`` (a new image; deterministic: no random draw)."""
    img = rgb
    if prm.blur > 0:
        import cv2

        img = cv2.GaussianBlur(img, (0, 0), sigmaX=prm.blur, sigmaY=prm.blur)
    if prm.darkness > 0:
        img = np.clip(img.astype(np.float32) * (1.0 - prm.darkness), 0, 255).astype(np.uint8)
    return img


class StallInjector(Injector):
    """camera_stall: ``stalled(t)`` — the backend then hands out its last frame (or none), unchanged."""

    def stalled(self, t: float) -> bool:
        """True while no new frame should be delivered."""
        now = self.active(t)
        if now:
            self.fired += 1
        return now


class PoseInjector(Injector):
    """mocap_noise, mocap_drift, mocap_jump: ``pose_offset(t) -> (dp (3,), dyaw rad)`` to add."""

    def pose_offset(self, t: float) -> tuple[np.ndarray, float]:
        """The error to add to the true pose at ``t`` (zero while inactive)."""
        prm = self.params
        active = self.active(t)
        if isinstance(prm, MocapJump):
            if not active or (not any(prm.offset) and prm.yaw_deg == 0):
                return np.zeros(3), 0.0
            if self.fired == 0:
                self.fire(t, f"offset {list(prm.offset)} m, yaw {prm.yaw_deg} deg")
            return np.asarray(prm.offset, dtype=float), math.radians(prm.yaw_deg)
        if isinstance(prm, MocapDrift):  # grows inside the window, then the bias stays
            if not prm.enabled or t < prm.start:
                return np.zeros(3), 0.0
            minutes = (min(t, prm.start + prm.duration) - prm.start) / 60.0
            direction = np.asarray(prm.direction, dtype=float)
            norm = float(np.linalg.norm(direction))
            unit = direction / norm if norm > 0 else np.zeros(3)
            self.fired += int(active)
            return unit * prm.rate * minutes, math.radians(prm.yaw_rate * minutes)
        if not active:
            return np.zeros(3), 0.0
        if isinstance(prm, MocapNoise):
            self.fired += 1
            return (
                self.rng.normal(0.0, prm.position, 3) if prm.position > 0 else np.zeros(3),
                float(self.rng.normal(0.0, math.radians(prm.yaw_deg))) if prm.yaw_deg > 0 else 0.0,
            )
        raise TypeError(f"{prm.name} is not a pose fault")  # pragma: no cover


class WindInjector(Injector):
    """wind_gust: ``wind_force(t) -> (3,)`` N in the world frame."""

    def wind_force(self, t: float) -> np.ndarray:
        """The force to apply at ``t`` (zero outside the gust)."""
        prm = self.params
        if not self.active(t):
            return np.zeros(3)
        self.fired += 1
        force = np.asarray(prm.force, dtype=float)
        if prm.turbulence > 0:
            force = force + self.rng.normal(0.0, prm.turbulence, 3)
        return force


class NmpcInjector(Injector):
    """nmpc_failure: ``nmpc_fails(t) -> bool`` — when True the backend flies the safe command instead."""

    def nmpc_fails(self, t: float) -> bool:
        """Draw whether this solve fails."""
        if not self.active(t) or self.rng.random() >= self.params.fraction:
            return False
        self.fire(t)
        return True


_INJECTORS: dict[type[FaultParams], type[Injector]] = {
    DepthNoise: FrameInjector,
    DepthDropout: FrameInjector,
    BadFrames: FrameInjector,
    RgbDegrade: FrameInjector,
    CameraStall: StallInjector,
    MocapNoise: PoseInjector,
    MocapDrift: PoseInjector,
    MocapJump: PoseInjector,
    WindGust: WindInjector,
    NmpcFailure: NmpcInjector,
}


DISCRETE = ("bad_frames", "nmpc_failure")
"""Faults that fire now and then inside their window (marked only when they fire)."""


def _acts(params: FaultParams) -> bool:
    """False for a listed fault whose amounts are all zero (it changes nothing, so marks nothing)."""
    amounts = {
        DepthNoise: lambda f: f.scale > 0,
        DepthDropout: lambda f: f.fraction > 0,
        RgbDegrade: lambda f: f.blur > 0 or f.darkness > 0,
        CameraStall: lambda f: f.duration > 0,
        MocapNoise: lambda f: f.position > 0 or f.yaw_deg > 0,
        MocapDrift: lambda f: f.rate > 0 or f.yaw_rate != 0,
        MocapJump: lambda f: any(f.offset) or f.yaw_deg != 0,
        WindGust: lambda f: any(f.force) or f.turbulence > 0,
    }
    test = amounts.get(type(params))
    return bool(test(params)) if test is not None else True


@dataclass(frozen=True)
class Faults:
    """The faults of one run (the checked ``faults:`` section): YAML name -> parameters."""

    entries: tuple[FaultParams, ...] = ()

    @property
    def enabled(self) -> bool:
        """True when any fault is switched on."""
        return any(f.enabled for f in self.entries)

    def get(self, name: str) -> FaultParams | None:
        """The parameters of fault ``name``, or None when it is not listed."""
        return next((f for f in self.entries if f.name == name), None)


class FaultInjector:
    """All the injectors of a run, called by the backend at four places (see docs/faults.md).

    With no faults (the default) every method returns its input or zero and nothing is drawn.
    """

    def __init__(self, faults: Faults = Faults(), run_seed: int = 0) -> None:
        self.injectors = [_INJECTORS[type(f)](f, run_seed) for f in faults.entries if f.enabled]
        self._frame = [i for i in self.injectors if isinstance(i, FrameInjector)]
        self._stall = [i for i in self.injectors if isinstance(i, StallInjector)]
        self._pose = [i for i in self.injectors if isinstance(i, PoseInjector)]
        self._wind = [i for i in self.injectors if isinstance(i, WindInjector)]
        self._nmpc = [i for i in self.injectors if isinstance(i, NmpcInjector)]
        self._read = 0
        self._marked: dict[str, int] = {}

    def corrupt_frame(
        self, depth: np.ndarray, rgb: np.ndarray | None, t: float
    ) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """Apply every frame fault in order; ``fired`` when any changed the frame."""
        fired = False
        for injector in self._frame:
            depth, rgb, hit = injector.corrupt_frame(depth, rgb, t)
            fired = fired or hit
        return depth, rgb, fired

    def corrupt_frame_deferred(
        self, depth: np.ndarray, t: float
    ) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray], bool]:
        """:meth:`corrupt_frame` for a frame whose RGB is rendered later (or never): (depth, the function
        that corrupts its RGB once rendered, fired). The RGB faults' windows are judged now, at the
        frame's time; they draw nothing at random, so the RGB comes out as :meth:`corrupt_frame` makes it.
        """
        fired, degrades = False, []
        for injector in self._frame:
            if isinstance(injector.params, RgbDegrade):
                prm = injector.rgb_fault(t)
                if prm is not None:
                    degrades.append(prm)
                    fired = True
                continue
            depth, _, hit = injector.corrupt_frame(depth, None, t)
            fired = fired or hit

        def corrupt_rgb(rgb: np.ndarray) -> np.ndarray:
            for prm in degrades:
                rgb = degrade_rgb(rgb, prm)
            return rgb

        return depth, corrupt_rgb, fired

    def camera_stalled(self, t: float) -> bool:
        """True while a camera stall is active."""
        return any([i.stalled(t) for i in self._stall])  # a list: every injector logs its window

    def pose_offset(self, t: float) -> tuple[np.ndarray, float]:
        """The summed position (m) and yaw (rad) error of the pose faults at ``t``."""
        dp, dyaw = np.zeros(3), 0.0
        for injector in self._pose:
            p, y = injector.pose_offset(t)
            dp, dyaw = dp + p, dyaw + y
        return dp, dyaw

    @property
    def has_wind(self) -> bool:
        """True when a wind fault is configured (without one, :meth:`wind_force` is always zero)."""
        return bool(self._wind)

    def wind_force(self, t: float) -> np.ndarray:
        """The summed external force (N, world) at ``t``."""
        force = np.zeros(3)
        for injector in self._wind:
            force = force + injector.wind_force(t)
        return force

    def nmpc_fails(self, t: float) -> bool:
        """True when this NMPC solve is to fail."""
        return any([i.nmpc_fails(t) for i in self._nmpc])

    @property
    def events(self) -> list[FaultEvent]:
        """Every event so far, in time order."""
        return sorted((e for i in self.injectors for e in i.events), key=lambda e: e.time)

    def new_events(self) -> list[FaultEvent]:
        """Events since the previous call (what a telemetry row marks)."""
        events = self.events
        fresh, self._read = events[self._read :], len(events)
        return fresh

    def active(self, t: float) -> list[str]:
        """Names of the faults whose window contains ``t`` (does not log)."""
        return [i.name for i in self.injectors if i.params.active(t)]

    def marks(self, t: float) -> list[str]:
        """What a telemetry row at ``t`` marks (the ``fault`` column): every continuous fault while its
        window is open, and a discrete one (a bad frame, a failed solve) only on the rows where it fired
        since the previous call."""
        fired = {
            i.name for i in self.injectors if i.name in DISCRETE and i.fired > self._marked.get(i.name, 0)
        }
        self._marked = {i.name: i.fired for i in self.injectors if i.name in DISCRETE}
        return [
            i.name
            for i in self.injectors
            if (i.name in fired) or (i.name not in DISCRETE and i.params.active(t) and _acts(i.params))
        ]


# ------------------------------------------------------------------------------------------ config
def fault_fields(cls: type[FaultParams]) -> list[dataclasses.Field]:
    """The configurable fields of a fault class (for the loader and the docs)."""
    return [f for f in dataclasses.fields(cls) if f.init]


def faults_from_config(config: Mapping[str, Any] | None, run_seed: int = 0) -> Faults:
    """:class:`Faults` from a ``faults:`` mapping that the mission loader has already checked.

    Raises ValueError or TypeError on a bad entry (the loader's own errors are the located ones).
    """
    if not config:
        return Faults()
    entries = []
    for name, values in config.items():
        if name == "seed":
            continue
        cls = FAULT_TYPES.get(name)
        if cls is None:
            raise ValueError(f"unknown fault '{name}' (one of {', '.join(FAULT_TYPES)})")
        kwargs = dict(values or {})
        for f in fault_fields(cls):
            if f.name in kwargs and isinstance(f.default, tuple):
                kwargs[f.name] = tuple(float(v) for v in kwargs[f.name])
        if "seed" not in kwargs and isinstance(config.get("seed"), int):
            kwargs["seed"] = derived_seed(config["seed"], name)
        entries.append(cls(**kwargs))
    return Faults(tuple(entries))


def reference_table() -> str:
    """docs/faults.md's table of every fault's keys (tests/test_faults.py keeps the page current)."""
    lines = ["| fault | key | type | default | unit | range | meaning |", "|---|---|---|---|---|---|---|"]
    common = {f.name: f.default for f in fault_fields(FaultParams)}
    rows = [("every fault", f) for f in fault_fields(FaultParams)]
    for name, cls in FAULT_TYPES.items():
        rows += [(f"`{name}`", f) for f in fault_fields(cls) if common.get(f.name, object()) != f.default]
    for label, f in rows:
        meta = f.metadata
        kind = {float: "number", int: "integer", bool: "bool", str: "string"}.get(f.type, "3 numbers")
        if isinstance(f.type, str):  # postponed annotations
            kind = {"float": "number", "int": "integer", "bool": "bool", "str": "string"}.get(
                f.type, "3 numbers"
            )
        lo, hi, choices = meta.get("minimum"), meta.get("maximum"), meta.get("choices")
        if choices:
            span = ", ".join(choices)
        elif lo is not None and hi is not None:
            span = f"[{lo:g}, {hi:g}]"
        elif lo is not None or hi is not None:
            span = f">= {lo:g}" if lo is not None else f"<= {hi:g}"
        else:
            span = ""
        default = f.default
        shown = "∞" if default == INF else (list(default) if isinstance(default, tuple) else default)
        if isinstance(shown, bool):
            shown = str(shown).lower()
        lines.append(
            f"| {label} | `{f.name}` | {kind} | `{shown}` | {meta.get('unit', '')} | {span} | "
            f"{meta.get('doc', '')} |"
        )
    return "\n".join(lines)
