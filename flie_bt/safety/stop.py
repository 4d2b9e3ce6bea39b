"""The one stop sequence after a safety rule (or any end in the air): hold where the vehicle is, then land.

Its users command the vehicle their own way — the runner (:func:`land_now`) and GatherFrame through the
Backend protocol (a hold reference, then ``land()``), the MAVLink backend through its setpoint stream and
MAV_CMD_NAV_LAND — but where to hold, for how long (the mission's ``safety.hold_time``, for every one of
them), and when the landing is due are decided here, once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from flie_bt.platform import BackendError, FlightState, Reference, VehicleState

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


def land_now(
    backend: Any,
    tick_period: float,
    messages: list[str],
    budget: float = 60.0,
    on_step: Callable[[], None] | None = None,
    raw: Any = None,
    hold_time: float = 0.0,
) -> None:
    """The runner's stop: hold the current pose for ``hold_time`` s (the mission's ``safety.hold_time``),
    land, let backend time pass until landed (bounded by ``budget`` s); what it does is appended to
    ``messages``.

    ``backend`` is the tree's (the safety layer's: the hold and the landing are checked like any other
    reference, a blocked landing column flown clear of first). When the layer refuses the landing, the
    vehicle lands where it is through ``raw``: hovering until the battery is gone is the worse choice.
    ``on_step`` runs after every step (the recorder's row); its errors never stop the landing.
    """

    def record() -> None:
        nonlocal on_step
        if on_step is None:
            return
        try:
            on_step()
        except Exception as exc:
            messages.append(f"recording stopped during the landing: {type(exc).__name__}: {exc}")
            on_step = None

    try:
        state = backend.state()
        if state.flight_state in DOWN:
            return
        if state.flight_state != FlightState.LANDING:
            stop = HoldThenLand(hold_time)
            try:
                backend.set_reference(stop.start(state, backend.time()))
                where = tuple(round(float(v), 2) for v in state.position)
                held = f" for {stop.hold_time:g} s" if stop.hold_time > 0 else ""
                messages.append(f"holding at {where}{held}, landing")
            except Exception as exc:
                messages.append(f"hold refused ({exc}), landing")
            else:
                while not stop.land_due(backend.time()):
                    backend.advance(tick_period)
                    record()
                    if backend.state().flight_state in DOWN:  # came down during the hold (a crash)
                        messages.append("on the ground during the hold")
                        return
        try:
            backend.land()
        except BackendError as exc:
            if raw is None or raw is backend:
                raise
            messages.append(f"{exc}: landing where it is")
            raw.land()
        start = backend.time()
        while backend.time() - start < budget:
            backend.advance(tick_period)
            record()
            if backend.state().flight_state in DOWN:
                messages.append("landed")
                return
        messages.append("landing did not finish in time")
    except Exception as exc:  # the vehicle may be gone; report and go on saving
        messages.append(f"safe stop failed: {type(exc).__name__}: {exc}")
