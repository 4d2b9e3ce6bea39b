"""The one stop sequence after a safety rule (or any end in the air): hold where the vehicle is, then land.

Its users command the vehicle their own way — the runner and GatherFrame through the Backend protocol (a
hold reference, then ``land()``), the MAVLink backend through its setpoint stream and MAV_CMD_NAV_LAND —
but where to hold, for how long, and when the landing is due are decided here, once.
"""

from __future__ import annotations

import numpy as np

from flie_bt.backends.base import FlightState, Reference, VehicleState

#: The flight states in which there is nothing left to stop.
DOWN = (FlightState.DISARMED, FlightState.LANDED, FlightState.FAILED)


class HoldThenLand:
    """Hold the pose the vehicle had when the stop began for ``hold_time`` s (0: land at once), then land."""

    def __init__(self, hold_time: float = 0.0) -> None:
        self.hold_time = float(hold_time)
        self.hold: Reference | None = None  # where the vehicle holds (None: no stop begun)
        self.landing = False
        self._since = 0.0

    def start(self, state: VehicleState, now: float) -> Reference:
        """Begin the stop at backend time ``now``: the reference that holds the vehicle where it is."""
        self.hold = Reference(np.asarray(state.position, dtype=float).copy(), float(state.yaw))
        self.landing = False
        self._since = now
        return self.hold

    def land_due(self, now: float) -> bool:
        """True once, when the hold has lasted ``hold_time`` (at once for 0): command the landing then."""
        if self.hold is None or self.landing or now - self._since < self.hold_time - 1e-9:
            return False
        self.landing = True
        return True
