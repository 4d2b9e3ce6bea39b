"""The run's safety rules, applied by the runner to every backend and every tree: geofence, controller.

A mission's ``safety:`` section sets them (all optional)::

    safety:
      geofence_min: [-4.0, -4.0, -0.5]   # world ENU box, m; leaving it (or a reference outside it) lands
      geofence_max: [6.0, 4.0, 3.0]
      controller_timeout: 2.0            # s of failed position-controller solves before landing; 0: off

Why in the runner and not in the tree: a rule that must hold whatever the tree does cannot depend on the
tree containing the right node. The camera rule is the tree's (GatherFrame), because only the tree
knows when it wants a frame; the mission time limit is the runner's too (``backend.max_time``).

* **Geofence** (on the estimated position, as a flight controller's fence is). The tree sees the backend
  through :class:`FencedBackend`, which refuses a reference outside the box (BackendError, so the
  behaviour that sent it fails with that message) before the vehicle flies it; the runner also checks the
  estimate every tick, for what a reference check cannot catch (a gust, an estimate jump). Either way
  the run stops: hold, land where the vehicle is, outcome ``geofence: ...``.
* **Controller watchdog**: the backend reports, in ``VehicleState.controller_failing_since``, since when
  its position controller has failed without a good solve in between. The backend already flies its
  fallback (the previous plan, then a position hold: :mod:`flie_bt.control.hold`); once the run of
  failures reaches ``controller_timeout``, the runner stops the tree and lands, outcome ``controller
  failed: ...``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flie_bt.backends.base import BackendError, Reference, VehicleState


@dataclass(frozen=True)
class Geofence:
    """An axis-aligned box in world ENU (m): the runner's fence, and the MAVLink backend's own."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not np.all(np.asarray(self.lower, dtype=float) < np.asarray(self.upper, dtype=float)):
            raise ValueError(
                f"geofence_min {list(self.lower)} must be below geofence_max {list(self.upper)} on every axis"
            )

    @classmethod
    def from_corners(cls, lower: Sequence[float] | None, upper: Sequence[float] | None) -> Geofence | None:
        """The fence of two optional corners (None: no fence); both or neither must be given."""
        if (lower is None) != (upper is None):
            raise ValueError("give both geofence_min and geofence_max, or neither")
        if lower is None or upper is None:
            return None
        return cls(tuple(float(v) for v in lower), tuple(float(v) for v in upper))  # type: ignore[arg-type]

    def contains(self, position: np.ndarray) -> bool:
        """True when ``position`` is inside the box (its faces included)."""
        p = np.asarray(position, dtype=float).reshape(3)
        return bool(np.all(p >= np.asarray(self.lower)) and np.all(p <= np.asarray(self.upper)))


@dataclass(frozen=True)
class SafetyParams:
    """The ``safety:`` section of a mission."""

    geofence_min: tuple[float, float, float] | None = field(
        default=None, metadata={"unit": "m", "doc": "lower corner of the fence box, world ENU (null: none)"}
    )
    geofence_max: tuple[float, float, float] | None = field(
        default=None, metadata={"unit": "m", "doc": "upper corner of the fence box, world ENU (null: none)"}
    )
    controller_timeout: float = field(
        default=2.0,
        metadata={
            "unit": "s",
            "minimum": 0.0,
            "maximum": 3600.0,
            "doc": "land after the position controller has failed this long without a good solve; 0: off",
        },
    )

    seen_space: bool = field(
        default=True,
        metadata={"doc": "check every reference against the seen-space map and stop before obstacles"},
    )
    clearance: float = field(
        default=0.5,
        metadata={
            "unit": "m",
            "minimum": 0.0,
            "maximum": 10.0,
            "doc": "a reference's path keeps this far "
            "from every seen (occupied) voxel; blocked paths are re-routed",
        },
    )
    stop_distance: float = field(
        default=0.4,
        metadata={
            "unit": "m",
            "minimum": 0.0,
            "maximum": 10.0,
            "doc": "stop and hold when the predicted motion comes this near a seen voxel",
        },
    )
    guard_horizon: float = field(
        default=1.0,
        metadata={"unit": "s", "minimum": 0.0, "maximum": 10.0, "doc": "how far ahead the guard predicts"},
    )
    voxel_size: float = field(
        default=0.1,
        metadata={"unit": "m", "minimum": 0.02, "maximum": 0.5, "doc": "seen-space voxel edge"},
    )
    map_range: float = field(
        default=6.0,
        metadata={"unit": "m", "minimum": 0.5, "maximum": 50.0, "doc": "farthest depth fused into the map"},
    )
    map_memory_mb: float = field(
        default=200.0,
        metadata={"unit": "MB", "minimum": 1.0, "maximum": 1e5, "doc": "bound on the map's voxel storage"},
    )

    def __post_init__(self) -> None:
        Geofence.from_corners(self.geofence_min, self.geofence_max)  # both or neither, min < max

    @property
    def fence(self) -> Geofence | None:
        """The geofence box (None: no fence)."""
        return Geofence.from_corners(self.geofence_min, self.geofence_max)


@dataclass(frozen=True)
class Violation:
    """A rule that fired: ``outcome`` is the run's outcome (``geofence: ...``, ``controller failed: ...``)."""

    time: float
    kind: str  # "geofence" | "controller"
    message: str

    @property
    def outcome(self) -> str:
        return f"{'geofence' if self.kind == 'geofence' else 'controller failed'}: {self.message}"


class SafetyMonitor:
    """Evaluates the rules; remembers the first violation (the one that ends the run)."""

    def __init__(self, params: SafetyParams | None = None) -> None:
        self.params = params if params is not None else SafetyParams()
        self.fence = self.params.fence
        self.violation: Violation | None = None

    def inside(self, position: np.ndarray) -> bool:
        """True when ``position`` is inside the geofence (always, without one)."""
        return self.fence is None or self.fence.contains(position)

    def check(self, state: VehicleState, now: float) -> Violation | None:
        """The violation that ends the run now (the first one found, kept), or None."""
        if self.violation is not None:
            return self.violation
        if not self.inside(state.position):
            self._fire(now, "geofence", f"the vehicle left the fence at {_where(state.position)}")
        since, timeout = state.controller_failing_since, self.params.controller_timeout
        if self.violation is None and since is not None and timeout > 0 and now - since >= timeout - 1e-9:
            self._fire(now, "controller", f"no good position-controller solve for {now - since:.1f} s")
        return self.violation

    def check_reference(self, reference: Reference, now: float) -> None:
        """Raise BackendError (and record the violation) for a reference outside the fence."""
        if not self.inside(reference.position):
            message = f"reference {_where(reference.position)} is outside the fence"
            self._fire(now, "geofence", message)
            raise BackendError(message)

    def _fire(self, now: float, kind: str, message: str) -> None:
        if self.violation is None:
            self.violation = Violation(now, kind, message)


class FencedBackend:
    """The backend as the tree sees it when a geofence is set: references (and a take-off) that would
    leave it are refused.

    Everything else passes through unchanged (``__getattr__``), so behaviours and extras keep working.
    """

    def __init__(self, backend: Any, monitor: SafetyMonitor) -> None:
        self._backend = backend
        self._monitor = monitor

    def set_reference(self, reference: Reference) -> None:
        """Forward ``reference`` if it is inside the fence; else BackendError, nothing sent."""
        self._monitor.check_reference(reference, self._backend.time())
        self._backend.set_reference(reference)

    def takeoff(self, altitude: float) -> None:
        """Start the climb if its top (``altitude`` above where the vehicle is) is inside the fence."""
        state = self._backend.state()
        top = np.asarray(state.position, dtype=float) + np.array([0.0, 0.0, float(altitude)])
        self._monitor.check_reference(Reference(top, float(state.yaw)), self._backend.time())
        self._backend.takeoff(altitude)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._backend, name)


def _where(position: np.ndarray) -> list[float]:
    return [round(float(v), 2) for v in np.asarray(position, dtype=float).reshape(3)]
