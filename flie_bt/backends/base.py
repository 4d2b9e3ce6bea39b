"""The Backend protocol: the handful of hooks a behaviour tree needs from a vehicle.

Modelled on Aerostack2's aerial platform: one small interface, many platforms, missions unchanged.
Every call is non-blocking; time passes only through :meth:`Backend.advance`. Frames are world ENU
(z up, yaw about +z from +x); a real-vehicle backend converts to NED/FRD at its own edge.
"""

from __future__ import annotations

import enum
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


@dataclass(frozen=True)
class SensorFrame:
    """One depth+RGB capture.

    ``depth`` is z-depth in metres along the optical axis (float32, H x W); invalid pixels are 0, NaN
    or Inf. ``rgb`` is H x W x 3 uint8 from the same pose (None when the camera has no colour stream).
    ``T_world_optical`` is the 4x4 camera pose at capture (optical frame: x right, y down, z forward).
    ``obstacles`` are the safety layer's occupied seen-space voxel centres (K x 3, world) near the camera,
    this frame fused in (None from a backend itself: the layer adds them, flie_bt.safety.layer).
    """

    depth: np.ndarray
    rgb: np.ndarray | None
    intrinsics: CameraIntrinsics
    T_world_optical: np.ndarray
    stamp: float
    obstacles: np.ndarray | None = None


@dataclass(frozen=True)
class Reference:
    """A position+yaw reference for the vehicle's position controller."""

    position: np.ndarray  # (3,) m, world ENU
    yaw: float  # rad


class BackendError(RuntimeError):
    """A backend could not do what was asked (refused arming, lost link, ...)."""


class ReferenceRefusedError(BackendError):
    """The safety layer refused a reference: no route to it keeps the clearance. The vehicle holds
    where it was going; a behaviour with other places to go (the next view) may try one of them."""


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
