"""The safety rules: one ``safety:`` section, rule objects, one monitor, one event type.

A mission's ``safety:`` section sets them (all optional)::

    safety:
      geofence_min: [-4.0, -4.0, -0.5]   # world ENU box, m; leaving it (or a reference outside it) lands
      geofence_max: [6.0, 4.0, 3.0]
      controller_timeout: 2.0            # s of failed position-controller solves before landing; 0: off
      heartbeat_timeout: 1.5             # MAVLink: s without a flight-controller heartbeat
      camera_timeout: 1.0                # MAVLink: s without a camera frame while airborne
      hold_time: 1.0                     # s of position hold before the landing command (every stop)

Each rule is an object with a ``kind`` and ``check(facts) -> message | None``: it reads :class:`Facts`
(what is known at one instant) and knows nothing of where they came from. A rule that fires becomes a
:class:`SafetyEvent`, kept by the :class:`SafetyMonitor` that evaluated it (the first one is the run's
end); the vehicle then holds and lands (:class:`flie_bt.safety.stop.HoldThenLand`).

* :class:`GeofenceRule` (on the estimated position, as a flight controller's fence is).
* :class:`ControllerWatchdog`: the backend reports, in ``VehicleState.controller_failing_since``, since
  when its position controller has failed without a good solve in between (it flies its fallback
  meanwhile: :mod:`flie_bt.control.hold`).
* :class:`HeartbeatRule` and :class:`CameraStallRule`: facts only a backend with a link can see (the
  heartbeat's age, since when a camera frame is overdue); GatherFrame's camera rule is a CameraStallRule
  on its pending request.

Who evaluates what: the runner, every tick, the geofence and the controller watchdog on the backend's
state, for every backend and every tree (a rule that must hold whatever the tree does cannot depend on
the tree containing the right node; the tree sees the backend through :class:`FencedBackend` or the
seen-space layer, which refuse a reference outside the fence); the MAVLink backend, at its control rate,
the heartbeat, the camera stall and the same geofence (:meth:`SafetyMonitor.for_link`); GatherFrame the
camera rule, because only the tree knows when it wants a frame.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from flie_bt.platform import BackendError, Reference, VehicleState

#: The keys a backend with link rules reads (MAVLink); the only ones its ``backend.safety:`` may hold.
LINK_KEYS = (
    "heartbeat_timeout",
    "camera_timeout",
    "camera_ready_timeout",
    "hold_time",
    "geofence_min",
    "geofence_max",
)


@dataclass(frozen=True)
class Geofence:
    """An axis-aligned box in world ENU (m)."""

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


def _number(default: float, unit: str, minimum: float, maximum: float, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "minimum": minimum, "maximum": maximum, "doc": doc})


def _timeout(default: float, doc: str) -> Any:
    return _number(default, "s", 0.0, 3600.0, doc)


@dataclass(frozen=True)
class SafetyParams:
    """The ``safety:`` section of a mission."""

    geofence_min: tuple[float, float, float] | None = field(
        default=None, metadata={"unit": "m", "doc": "lower corner of the fence box, world ENU (null: none)"}
    )
    geofence_max: tuple[float, float, float] | None = field(
        default=None, metadata={"unit": "m", "doc": "upper corner of the fence box, world ENU (null: none)"}
    )
    controller_timeout: float = _timeout(
        2.0, "land after the position controller has failed this long without a good solve; 0: off"
    )
    heartbeat_timeout: float = _timeout(1.5, "MAVLink: hold, then land after this long without a heartbeat")
    camera_timeout: float = _timeout(1.0, "MAVLink: hold, then land after this long without a camera frame")
    camera_ready_timeout: float = _timeout(10.0, "MAVLink: arming waits this long for the first camera frame")
    hold_time: float = _timeout(1.0, "position hold of every stop (rule, time limit, Ctrl-C), before landing")

    seen_space: bool = field(
        default=True,
        metadata={"doc": "check every reference against the seen-space map and stop before obstacles"},
    )
    clearance: float = _number(
        0.5,
        "m",
        0.0,
        10.0,
        "a reference's path keeps this far from every seen (occupied) voxel; blocked paths are re-routed",
    )
    tracking_margin: float = _number(
        0.05,
        "m",
        0.0,
        10.0,
        "references keep clearance + this from seen voxels: the vehicle, which follows them within a few "
        "cm (and whose estimate is off by a few more), keeps clearance itself",
    )
    min_height: float = _number(
        0.3,
        "m",
        0.0,
        100.0,
        "an airborne reference lower than this above the ground (z = 0; the map leaves the ground out) is "
        "refused; take-off and landing are not references",
    )
    stop_distance: float = _number(
        0.4, "m", 0.0, 10.0, "stop and hold when the predicted motion comes this near a seen voxel"
    )
    guard_horizon: float = _number(1.0, "s", 0.0, 10.0, "how far ahead the guard predicts")
    voxel_size: float = _number(0.1, "m", 0.02, 0.5, "seen-space voxel edge")
    map_range: float = _number(6.0, "m", 0.5, 50.0, "farthest depth fused into the map")
    map_memory_mb: float = _number(200.0, "MB", 1.0, 1e5, "bound on the map's voxel storage")
    map_depth_noise: float = _number(
        0.005,
        "1/m",
        0.0,
        1.0,
        "the camera's depth noise σ(Z) = map_depth_noise·Z²: a hit whose σ exceeds half a voxel counts once "
        "another frame confirms it; 0 = every hit at once",
    )

    def __post_init__(self) -> None:
        Geofence.from_corners(self.geofence_min, self.geofence_max)  # both or neither, min < max

    @property
    def fence(self) -> Geofence | None:
        """The geofence box (None: no fence)."""
        return Geofence.from_corners(self.geofence_min, self.geofence_max)


@dataclass(frozen=True)
class Facts:
    """What the rules read at one instant (backend seconds); a rule whose fact is None does not apply."""

    now: float
    position: np.ndarray | None = None  # the estimate, world ENU
    controller_failing_since: float | None = None
    heartbeat_age: float | None = None  # s since the flight controller's last heartbeat
    camera_waiting_since: float | None = None  # since when a wanted camera frame has not come

    @classmethod
    def of_state(cls, state: VehicleState, now: float) -> Facts:
        """The facts a backend's state holds (position, controller)."""
        return cls(now, state.position, controller_failing_since=state.controller_failing_since)


_OUTCOMES = {"controller": "controller failed", "camera": "camera failed", "heartbeat": "link lost"}


@dataclass(frozen=True)
class SafetyEvent:
    """A rule that fired, a fact a backend recorded (``takeover``), or what the seen-space layer did
    instead of what was asked (an intervention)."""

    time: float  # backend clock, s
    kind: str  # rules: "geofence" | "controller" | "heartbeat" | "camera"; the backend: "takeover";
    # the seen-space layer's interventions (they do not end the run): "reroute" | "refused" | "stop"
    message: str

    @property
    def outcome(self) -> str:
        """The run's outcome when this event ends it (``geofence: ...``, ``controller failed: ...``)."""
        return f"{_OUTCOMES.get(self.kind, self.kind)}: {self.message}"

    def __str__(self) -> str:
        return f"safety t={self.time:.2f} s {self.kind}: {self.message}"


class Rule(Protocol):
    """One safety rule: its ``kind`` and why it fires on ``facts`` now (None: it does not)."""

    kind: ClassVar[str]

    def check(self, facts: Facts) -> str | None: ...


@dataclass(frozen=True)
class GeofenceRule:
    """The estimate has left the fence."""

    fence: Geofence
    kind: ClassVar[str] = "geofence"

    def check(self, facts: Facts) -> str | None:
        if facts.position is None or self.fence.contains(facts.position):
            return None
        return f"the vehicle left the fence at {_where(facts.position)}"


@dataclass(frozen=True)
class ControllerWatchdog:
    """The position controller has failed ``timeout`` s without a good solve in between (0: off)."""

    timeout: float
    kind: ClassVar[str] = "controller"

    def check(self, facts: Facts) -> str | None:
        since = facts.controller_failing_since
        if since is None or self.timeout <= 0 or facts.now - since < self.timeout - 1e-9:
            return None
        return f"no good position-controller solve for {facts.now - since:.1f} s"


@dataclass(frozen=True)
class HeartbeatRule:
    """No flight-controller heartbeat for more than ``timeout`` s (0: off)."""

    timeout: float
    kind: ClassVar[str] = "heartbeat"

    def check(self, facts: Facts) -> str | None:
        age = facts.heartbeat_age
        if age is None or self.timeout <= 0 or not age > self.timeout:
            return None
        return f"no flight-controller heartbeat for {age:.2f} s"


@dataclass(frozen=True)
class CameraStallRule:
    """A wanted camera frame has not come for ``timeout`` s (0: off)."""

    timeout: float
    kind: ClassVar[str] = "camera"

    def check(self, facts: Facts) -> str | None:
        since = facts.camera_waiting_since
        if since is None or self.timeout <= 0 or facts.now - since < self.timeout:
            return None
        return f"no camera frame for {facts.now - since:.2f} s"


class SafetyMonitor:
    """Evaluates its rules in order; keeps every event, and the first (the one that ends the run) stays
    the answer of :meth:`check` from then on."""

    def __init__(
        self,
        params: SafetyParams | None = None,
        rules: Sequence[Rule] | None = None,
        log: logging.Logger | None = None,
    ) -> None:
        """``rules`` default to the runner's (geofence, controller watchdog); ``log`` warns each event."""
        self.params = params if params is not None else SafetyParams()
        self.fence = self.params.fence
        if rules is None:
            fence = (GeofenceRule(self.fence),) if self.fence is not None else ()
            rules = (*fence, ControllerWatchdog(self.params.controller_timeout))
        self.rules: tuple[Rule, ...] = tuple(rules)
        self.events: list[SafetyEvent] = []
        self._log = log

    @classmethod
    def for_link(cls, params: SafetyParams, log: logging.Logger | None = None) -> SafetyMonitor:
        """The rules of a backend with a flight-controller link: heartbeat, camera stall, geofence."""
        fence = (GeofenceRule(params.fence),) if params.fence is not None else ()
        rules = (HeartbeatRule(params.heartbeat_timeout), CameraStallRule(params.camera_timeout), *fence)
        return cls(params, rules, log)

    @property
    def violation(self) -> SafetyEvent | None:
        """The first event (None: none yet)."""
        return self.events[0] if self.events else None

    def inside(self, position: np.ndarray) -> bool:
        """True when ``position`` is inside the geofence (always, without one)."""
        return self.fence is None or self.fence.contains(position)

    def check(self, facts: Facts) -> SafetyEvent | None:
        """The event that ends the run: the first one so far, else the first rule that fires now."""
        if self.events:
            return self.events[0]
        for rule in self.rules:
            message = rule.check(facts)
            if message is not None:
                return self.record(facts.now, rule.kind, message)
        return None

    def check_reference(self, reference: Reference, now: float) -> None:
        """Raise BackendError (and record the event) for a reference outside the fence."""
        if not self.inside(reference.position):
            message = f"reference {_where(reference.position)} is outside the fence"
            self.record(now, "geofence", message)
            raise BackendError(message)

    def record(self, now: float, kind: str, message: str) -> SafetyEvent:
        """Keep (and log) an event."""
        event = SafetyEvent(now, kind, message)
        self.events.append(event)
        if self._log is not None:
            self._log.warning("safety (%s) at t=%.2f s: %s", kind, now, message)
        return event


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
