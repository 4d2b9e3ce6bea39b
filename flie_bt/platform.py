"""The platform interface: the Backend protocol, the handful of hooks a behaviour tree needs from a vehicle.

Modelled on Aerostack2's aerial platform: one small interface, many platforms, missions unchanged. It
sits below every layer that speaks it (behaviours, safety, the backends, ros2, the loopback flight
controller), so none of them imports another to reach it.
Every call is non-blocking; time passes only through :meth:`Backend.advance`. Frames are world ENU
(z up, yaw about +z from +x); a real-vehicle backend converts to NED/FRD at its own edge.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from flie_bt.perception.camera import CameraIntrinsics


class FlightState(enum.Enum):
    """What the vehicle is doing, as the backend sees it."""

    DISARMED = "disarmed"
    LANDED = "landed"  # armed, on the ground
    TAKING_OFF = "taking_off"
    FLYING = "flying"  # tracking position+yaw references
    LANDING = "landing"
    FAILED = "failed"  # crashed, collided, link lost for good: the mission cannot go on


@dataclass(frozen=True)
class VehicleState:
    """The vehicle's estimated state at ``stamp`` (backend clock, seconds).

    ``controller_failing_since`` is the backend time of the first of the position controller's current
    run of failed solves (None while it is healthy, or when the flight controller itself flies the
    references): the runner's controller watchdog lands the vehicle when the run lasts too long.
    """

    position: np.ndarray  # (3,) m, world ENU
    yaw: float  # rad, in [-pi, pi]
    stamp: float
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) m/s, world
    roll: float = 0.0
    pitch: float = 0.0
    flight_state: FlightState = FlightState.FLYING
    controller_failing_since: float | None = None
    # Set by the safety layer (flie_bt.safety) while it holds the vehicle short of a seen obstacle: why,
    # and since when; the behaviour that sent the reference fails with it (FlieBehaviour).
    safety_block: str | None = None
    safety_block_since: float | None = None


class DeferredImage:
    """A colour image made on first use, once: a simulated camera's RGB, which few frames' decisions read.

    In simulation the colour image costs most of a frame (PyBullet rasterises it; the depth can come from
    the world's geometry, flie_bt.backends.pybullet.camera), and only scene recognition looks at it, on
    a few frames a loop. ``render`` must give the image the camera saw at capture whenever it is called
    (the simulated scene is static, and the backend renders from the capture's camera matrices).
    """

    def __init__(self, render: Callable[[], np.ndarray]) -> None:
        self._render: Callable[[], np.ndarray] | None = render
        self._image: np.ndarray | None = None

    @property
    def ready(self) -> bool:
        """Whether the image exists already (reading it costs nothing)."""
        return self._render is None

    def image(self) -> np.ndarray:
        """The image, rendered now if it has not been yet."""
        if self._render is not None:
            self._image, self._render = self._render(), None
        assert self._image is not None
        return self._image


@dataclass(frozen=True)
class SensorFrame:
    """One depth+RGB capture.

    ``depth`` is z-depth in metres along the optical axis (float32, H x W); invalid pixels are 0, NaN
    or Inf. ``colour`` is the RGB image, H x W x 3 uint8 from the same pose: an array, a
    :class:`DeferredImage` (a simulated camera renders it on the first read of :attr:`rgb`) or None
    (the camera has no colour stream); read it through :attr:`rgb`.
    ``T_world_optical`` is the 4x4 camera pose at capture (optical frame: x right, y down, z forward).
    ``obstacles`` are the safety layer's occupied seen-space voxel centres (K x 3, world) near the camera,
    this frame fused in (None from a backend itself: the layer adds them, flie_bt.safety.layer).
    """

    depth: np.ndarray
    colour: np.ndarray | DeferredImage | None
    intrinsics: CameraIntrinsics
    T_world_optical: np.ndarray
    stamp: float
    obstacles: np.ndarray | None = None

    @property
    def rgb(self) -> np.ndarray | None:
        """The RGB image (rendered now if it was deferred), or None without a colour stream."""
        colour = self.colour
        return colour.image() if isinstance(colour, DeferredImage) else colour

    @property
    def has_rgb(self) -> bool:
        """Whether the frame has a colour image (rendered or not): :attr:`rgb` is not None."""
        return self.colour is not None

    @property
    def rendered_rgb(self) -> np.ndarray | None:
        """The RGB image if it exists without rendering (what a recorder saves), else None."""
        colour = self.colour
        if isinstance(colour, DeferredImage):
            return colour.image() if colour.ready else None
        return colour


@dataclass(frozen=True)
class Reference:
    """A position+yaw reference for the vehicle's position controller."""

    position: np.ndarray  # (3,) m, world ENU
    yaw: float  # rad


class BackendError(RuntimeError):
    """A backend could not do what was asked (refused arming, lost link, ...)."""


class ReferenceRefusedError(BackendError):
    """The safety layer refused a reference: no route to it keeps the clearance. The vehicle holds
    where it was going; a behaviour with other places to go (the next view) may try one of them.

    ``obstacle`` (world, m), when set, is the seen obstacle the reference itself is too near: within
    ``clearance`` of it. A behaviour may move its reference clear of it and send again."""

    def __init__(self, message: str, obstacle: np.ndarray | None = None, clearance: float = 0.0):
        super().__init__(message)
        self.obstacle = obstacle
        self.clearance = clearance


@runtime_checkable
class Backend(Protocol):
    """What every backend offers. Behaviours receive one via ``setup(backend=...)``."""

    def arm(self) -> None:
        """Arm the motors (on the ground)."""

    def takeoff(self, altitude: float) -> None:
        """Start climbing to ``altitude`` (m) above the take-off point; returns at once."""

    def land(self) -> None:
        """Start descending to land where the vehicle is; returns at once."""

    def state(self) -> VehicleState:
        """The latest vehicle state."""

    def frame(self) -> SensorFrame | None:
        """The latest sensor frame, captured on demand in simulation; None when no frame is available."""

    def set_reference(self, reference: Reference) -> None:
        """Hold or fly to ``reference``: the controller tracks it until the next one."""

    def time(self) -> float:
        """The backend's clock in seconds (simulated time, or the wall clock on a real vehicle)."""

    def advance(self, duration: float) -> None:
        """Let ``duration`` seconds pass: the simulation steps its physics, a real vehicle sleeps."""

    def close(self) -> None:
        """Release the backend's resources (disconnect, stop threads); safe to call twice."""
