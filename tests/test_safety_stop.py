"""HoldThenLand: where the vehicle holds, and when the landing is due (at once, or after the hold)."""

import numpy as np

from flie_bt.backends.base import FlightState, VehicleState
from flie_bt.safety.stop import HoldThenLand


def flying(position, yaw=0.5) -> VehicleState:
    return VehicleState(np.asarray(position, dtype=float), yaw, 0.0, flight_state=FlightState.FLYING)


def test_the_hold_is_where_the_vehicle_was_when_the_stop_began():
    state = flying([1.0, 2.0, 1.5])
    stop = HoldThenLand(1.0)
    hold = stop.start(state, now=10.0)
    state.position[0] = 9.0  # the vehicle moves on: the hold does not
    assert hold.position.tolist() == [1.0, 2.0, 1.5] and hold.yaw == 0.5 and stop.hold is hold


def test_the_landing_is_due_once_after_the_hold_time():
    stop = HoldThenLand(1.0)
    assert not stop.land_due(100.0)  # no stop begun
    stop.start(flying([0, 0, 1]), now=10.0)
    assert not stop.land_due(10.95)
    assert stop.land_due(11.0) and stop.landing
    assert not stop.land_due(12.0)  # once


def test_without_a_hold_time_the_landing_is_due_at_once():
    stop = HoldThenLand()
    stop.start(flying([0, 0, 1]), now=3.0)
    assert stop.land_due(3.0)
