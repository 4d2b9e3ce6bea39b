"""HoldThenLand: where the vehicle holds, and when the landing is due (at once, or after the hold)."""

import numpy as np

from flie_bt.platform import FlightState, Reference, VehicleState
from flie_bt.safety.stop import HoldThenLand, land_now
from flie_bt.testing import scripted_backend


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


class Spy:
    """A backend seen through the protocol, keeping the references it is sent."""

    def __init__(self, backend) -> None:
        self.backend, self.references = backend, []

    def set_reference(self, reference: Reference) -> None:
        self.references.append(reference)
        self.backend.set_reference(reference)

    def __getattr__(self, name):
        return getattr(self.backend, name)


def test_land_now_holds_where_the_vehicle_is_then_lands_and_says_so():
    backend = scripted_backend(start=(1.0, 0.0, 1.2), flying=True)
    backend.set_reference(Reference(np.array([3.0, 0.0, 1.2]), 0.0))
    backend.advance(0.5)  # on its way to x = 3
    here, spy, messages, rows = backend.state().position.copy(), Spy(backend), [], []
    land_now(spy, 0.1, messages, on_step=lambda: rows.append(backend.time()))
    assert [r.position.tolist() for r in spy.references] == [here.tolist()]  # the hold, then the landing
    assert messages == [f"holding at {tuple(round(float(v), 2) for v in here)}, landing", "landed"]
    assert backend.state().flight_state is FlightState.LANDED and len(rows) > 1  # a row per step


def test_land_now_holds_for_the_hold_time_before_it_lands():
    backend = scripted_backend(start=(1.0, 0.0, 1.2), flying=True)
    messages, rows = [], []
    land_now(backend, 0.1, messages, on_step=lambda: rows.append(backend.state().flight_state), hold_time=0.5)
    assert messages == ["holding at (1.0, 0.0, 1.2) for 0.5 s, landing", "landed"]
    assert rows[:5] == [FlightState.FLYING] * 5 and rows[5] is FlightState.LANDING  # 5 steps of 0.1 s


def test_land_now_on_the_ground_does_nothing():
    messages = []
    land_now(scripted_backend(), 0.1, messages)
    assert messages == []
