"""The position loop both NMPC-flown backends run: governor rate, hover-thrust estimator (bound, settled
guard), failing_since, the NMPC's fallback. Expected values are worked by hand from the parameters."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.control.model import GRAVITY
from flie_bt.control.nmpc import Nmpc, NmpcParams, NmpcResult, YawController
from flie_bt.control.position_loop import PositionLoop, PositionLoopParams, move_towards

PARAMS = PositionLoopParams(rate=20.0, max_speed=0.6, hover_gain=1.5, hover_bias_max=2.0)


class StubNmpc:
    """Hovers (T = 9.81, level) and answers ok or not as told; records what it was asked."""

    def __init__(self, ok: list[bool] | None = None) -> None:
        self.ok = list(ok or [])
        self.solves: list[dict] = []
        self.fallbacks: list[tuple] = []
        self.resets = 0

    def solve(self, state, reference_position, reference_velocity=None, yaw=0.0, yaw_rate=0.0):
        self.solves.append({"reference": reference_position.copy(), "yaw": yaw, "yaw_rate": yaw_rate})
        ok = self.ok.pop(0) if self.ok else True
        return NmpcResult(0.01, 0.02, 9.81, ok, 0.0, "ok" if ok else "failed")

    def fallback(self, status, state=None, reference_position=None, yaw=0.0):
        self.fallbacks.append((status, np.array(state), np.array(reference_position), yaw))
        return NmpcResult(0.0, 0.0, 9.81, False, 0.0, status + " (stub fallback)")

    def reset(self) -> None:
        self.resets += 1


def make_loop(nmpc=None, params: PositionLoopParams = PARAMS, at=(0.0, 0.0, 1.0)) -> PositionLoop:
    loop = PositionLoop(nmpc or StubNmpc(), YawController(1.5, 0.8), params)
    loop.idle(np.array(at))
    return loop


def x_at(position, velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([*position, *velocity, 0.0, 0.0])


def test_move_towards_moves_at_most_max_step_along_the_line():
    assert move_towards(np.zeros(3), np.array([3.0, 4.0, 0.0]), 1.0) == pytest.approx([0.6, 0.8, 0.0])
    target = np.array([0.1, 0.0, 0.0])
    reached = move_towards(np.zeros(3), target, 1.0)
    assert reached.tolist() == [0.1, 0.0, 0.0] and reached is not target


def test_the_set_point_moves_at_max_speed_and_the_nmpc_tracks_it():
    nmpc = StubNmpc()
    loop = make_loop(nmpc)
    target = np.array([1.0, 0.0, 1.0])
    for k in range(10):
        loop.step(x_at([0.0, 0.0, 1.0]), 0.0, target, 0.0, 0.05 * k)
    assert loop.setpoint == pytest.approx([0.3, 0.0, 1.0])  # 0.6 m/s x 0.5 s
    assert nmpc.solves[-1]["reference"] == pytest.approx([0.3, 0.0, 1.0])  # the set point, not the target
    for k in range(23):
        loop.step(x_at([0.0, 0.0, 1.0]), 0.0, target, 0.0, 0.5 + 0.05 * k)
    assert loop.setpoint[0] == pytest.approx(0.99)
    loop.step(x_at([0.0, 0.0, 1.0]), 0.0, target, 0.0, 1.7)
    assert loop.setpoint.tolist() == [1.0, 0.0, 1.0]  # the last step lands on the target exactly


def test_a_speed_override_sets_the_rate_for_that_step():
    loop = make_loop(at=(0.0, 0.0, 2.0))
    loop.step(x_at([0.0, 0.0, 2.0]), 0.0, np.array([0.0, 0.0, 0.0]), 0.0, 0.0, speed=0.4)
    assert loop.setpoint == pytest.approx([0.0, 0.0, 1.98])  # a landing's 0.4 m/s: 2 cm a step


def test_the_yaw_loop_rate_goes_to_the_command_and_the_nmpc():
    nmpc = StubNmpc()
    loop = make_loop(nmpc)
    u = loop.step(x_at([0.0, 0.0, 1.0]), 0.0, np.array([0.0, 0.0, 1.0]), 0.2, 0.0)
    assert u.yaw_rate == pytest.approx(0.3) and nmpc.solves[-1]["yaw_rate"] == pytest.approx(0.3)  # 1.5 x 0.2
    u = loop.step(x_at([0.0, 0.0, 1.0]), 0.0, np.array([0.0, 0.0, 1.0]), 2.0, 0.05)
    assert u.yaw_rate == pytest.approx(0.8)  # clipped
    assert (u.roll, u.pitch) == (0.01, 0.02)


def test_the_hover_bias_integrates_the_altitude_error_into_the_thrust():
    loop = make_loop()
    target = np.array([0.0, 0.0, 1.0])
    for k in range(4):
        u = loop.step(x_at([0.0, 0.0, 0.9]), 0.0, target, 0.0, 0.05 * k)  # 10 cm low
    assert loop.hover_bias == pytest.approx(4 * 1.5 * 0.1 * 0.05)  # 0.03 m/s²
    assert u.thrust == pytest.approx(9.81 + 0.03)


@pytest.mark.parametrize("z, bound", [(-100.0, 2.0), (100.0, -2.0)])
def test_the_hover_bias_is_bounded(z, bound):
    loop = make_loop()
    u = loop.step(x_at([0.0, 0.0, z]), 0.0, np.array([0.0, 0.0, 1.0]), 0.0, 0.0)
    assert loop.hover_bias == bound and u.thrust == pytest.approx(9.81 + bound)


def test_the_hover_bias_waits_while_the_set_point_climbs():
    loop = make_loop()  # set point at 1 m, target at 2 m: 34 steps of 3 cm
    target = np.array([0.0, 0.0, 2.0])
    for k in range(33):
        loop.step(x_at([0.0, 0.0, 0.5]), 0.0, target, 0.0, 0.05 * k)
    assert loop.hover_bias == 0.0 and loop.setpoint[2] == pytest.approx(1.99)
    loop.step(x_at([0.0, 0.0, 0.5]), 0.0, target, 0.0, 1.65)  # arrived: 1.5 m low
    assert loop.hover_bias == pytest.approx(1.5 * 1.5 * 0.05)


def test_a_level_move_keeps_the_estimator_on_and_estimate_hover_false_stops_it():
    loop = make_loop()
    loop.step(x_at([0.0, 0.0, 0.9]), 0.0, np.array([5.0, 0.0, 1.0]), 0.0, 0.0)
    assert loop.hover_bias == pytest.approx(1.5 * 0.1 * 0.05)
    bias = loop.hover_bias
    loop.step(x_at([0.0, 0.0, 0.9]), 0.0, np.array([5.0, 0.0, 1.0]), 0.0, 0.05, estimate_hover=False)
    assert loop.hover_bias == bias


def test_failing_since_is_the_first_failure_of_the_current_run():
    loop = make_loop(StubNmpc(ok=[True, False, False, True, False]))
    seen = []
    for k in range(5):
        loop.step(x_at([0.0, 0.0, 1.0]), 0.0, np.array([0.0, 0.0, 1.0]), 0.0, 0.05 * k)
        seen.append(loop.failing_since)
    assert seen == [None, 0.05, 0.05, None, 0.2]
    loop.idle(np.array([0.0, 0.0, 0.0]))  # on the ground: no controller, no failure
    assert loop.failing_since is None


def test_a_forced_failure_flies_the_nmpc_fallback_on_the_set_point():
    nmpc = StubNmpc()
    loop = make_loop(nmpc)
    x = x_at([0.0, 0.0, 1.0])
    u = loop.step(x, 0.3, np.array([1.0, 0.0, 1.0]), 0.0, 2.0, fail="injected failure")
    assert nmpc.solves == [] and u.result.status == "injected failure (stub fallback)"
    status, state, setpoint, yaw = nmpc.fallbacks[0]
    assert status == "injected failure" and state.tolist() == x.tolist() and yaw == 0.3
    assert setpoint == pytest.approx([0.03, 0.0, 1.0])
    assert loop.failing_since == 2.0


def test_restart_forgets_the_warm_start_the_bias_and_the_failures():
    nmpc = StubNmpc(ok=[False])
    loop = make_loop(nmpc)
    loop.step(x_at([0.0, 0.0, 0.5]), 0.0, np.array([0.0, 0.0, 1.0]), 0.0, 1.0)
    assert loop.hover_bias != 0.0 and loop.failing_since == 1.0
    loop.restart(np.array([2.0, 1.0, 0.05]))
    assert nmpc.resets == 1 and loop.hover_bias == 0.0 and loop.failing_since is None
    assert loop.setpoint.tolist() == [2.0, 1.0, 0.05]


def test_failures_end_in_the_position_hold():
    """With the real NMPC: after its previous plan runs out, the PD hold flies; at rest on the set point
    that is level at hover thrust."""
    loop = make_loop(Nmpc(NmpcParams(horizon=15), solver="rti"), at=(0.0, 0.0, 1.5))
    here, target = x_at([0.0, 0.0, 1.5]), np.array([0.0, 0.0, 1.5])
    assert loop.step(here, 0.0, target, 0.0, 0.0, estimate_hover=False).result.ok
    steps = loop.nmpc.params.fallback_steps
    for k in range(steps + 1):
        u = loop.step(here, 0.0, target, 0.0, 0.05 * (k + 1), estimate_hover=False, fail="injected failure")
    assert "position hold" in u.result.status and loop.failing_since == 0.05
    assert (u.roll, u.pitch, u.thrust) == pytest.approx((0.0, 0.0, GRAVITY), abs=1e-9)
