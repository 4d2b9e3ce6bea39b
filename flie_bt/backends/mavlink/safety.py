"""Safety rules of the real-vehicle backend: link loss, camera stall, geofence.

Each rule, when it first fires, becomes a :class:`SafetyEvent` (logged on ``flie_bt.mavlink`` and kept
in :attr:`SafetyMonitor.events`); the backend then reports FlightState.FAILED (the mission cannot go on),
holds the current position for ``hold_time`` and commands a landing. Pilot takeover (the flight
controller leaving OFFBOARD/GUIDED without being asked) is detected by the backend's mode logic and
stops every setpoint at once; it is recorded here too.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from flie_bt.safety import Geofence

LOG = logging.getLogger("flie_bt.mavlink")


@dataclass(frozen=True)
class SafetyParams:
    """Thresholds (backend seconds) and the geofence box (world ENU, metres; None: no fence)."""

    heartbeat_timeout: float = 1.5  # s without a flight-controller HEARTBEAT
    camera_timeout: float = 1.0  # s without a camera frame while one is wanted
    camera_ready_timeout: float = 10.0  # s (backend and wall) arming waits for the camera's first frame
    hold_time: float = 1.0  # s of position hold before landing
    geofence_min: tuple[float, float, float] | None = None
    geofence_max: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class SafetyEvent:
    """One safety rule that fired."""

    time: float
    kind: str  # "heartbeat" | "camera" | "geofence" | "takeover"
    message: str


@dataclass
class SafetyMonitor:
    """Evaluates the rules every control period."""

    params: SafetyParams = field(default_factory=SafetyParams)
    events: list[SafetyEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._fence = Geofence.from_corners(self.params.geofence_min, self.params.geofence_max)

    def inside(self, position: np.ndarray) -> bool:
        """True when ``position`` is inside the geofence (always, without one)."""
        return self._fence is None or self._fence.contains(position)

    def check(
        self,
        now: float,
        heartbeat_age: float,
        camera_waiting_since: float | None,
        position: np.ndarray | None,
    ) -> SafetyEvent | None:
        """The first rule that fires now, or None."""
        prm = self.params
        if heartbeat_age > prm.heartbeat_timeout:
            return self.record(now, "heartbeat", f"no flight-controller heartbeat for {heartbeat_age:.2f} s")
        if camera_waiting_since is not None and now - camera_waiting_since >= prm.camera_timeout:
            return self.record(now, "camera", f"no camera frame for {now - camera_waiting_since:.2f} s")
        if position is not None and not self.inside(position):
            where = np.round(np.asarray(position, dtype=float), 2).tolist()
            return self.record(now, "geofence", f"outside the geofence at {where}")
        return None

    def record(self, now: float, kind: str, message: str) -> SafetyEvent:
        """Keep and log an event."""
        event = SafetyEvent(now, kind, message)
        self.events.append(event)
        LOG.warning("safety (%s) at t=%.2f s: %s", kind, now, message)
        return event
