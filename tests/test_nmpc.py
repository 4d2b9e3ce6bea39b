"""The NMPC in closed loop: on its own model (steps settle, bounds hold, yaw rotates the command,
failures give a safe command without raising) and on a plant that differs from it (other lags, gains
and drag, integrated at 240 Hz, the command applied one control step late); the yaw loop turns the
short way. tests/test_pybullet_flight_controller.py flies it on the PyBullet vehicle."""

import dataclasses
import math

import numpy as np
import pytest

from flie_bt.control.model import GRAVITY, ModelParams, discrete_model
from flie_bt.control.nmpc import Controller, Nmpc, NmpcParams, YawController

P = NmpcParams()
F = discrete_model(P.dt, P.model)
START = np.array([0.0, 0.0, 1.5, 0, 0, 0, 0, 0])


def target(dx, dy, dz):
    return START[:3] + np.array([dx, dy, dz], dtype=float)


@pytest.fixture(scope="module")
def nmpc() -> Nmpc:
    return Nmpc(P, solver="rti")


def closed_loop(ctrl: Nmpc, x0, ref, steps, yaw=0.0, v_ref=None):
    ctrl.reset()
    x = np.array(x0, dtype=float)
    xs, us = [], []
    for _ in range(steps):
        res = ctrl.solve(x, ref, v_ref, yaw=yaw)
        assert res.ok, res.status
        u = np.array([res.thrust, res.roll_cmd, res.pitch_cmd])
        x = np.asarray(F(x, u, yaw)).ravel()
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us)


def assert_within_bounds(us):
    u_prev = np.r_[GRAVITY, 0.0, 0.0]
    du = np.diff(np.vstack([u_prev, us]), axis=0)
    assert us[:, 0].min() >= P.thrust_min - 1e-6 and us[:, 0].max() <= P.thrust_max + 1e-6
    assert np.abs(us[:, 1:]).max() <= P.tilt_max + 1e-6
    assert np.abs(du[:, 1:]).max() <= P.tilt_rate_max + 1e-6


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_metre_step_settles_within_bounds(nmpc, axis, sign):
    ref = START[:3].copy()
    ref[axis] += sign
    xs, us = closed_loop(nmpc, START, ref, steps=80)  # 4 s
    err = np.abs(xs[:, :3] - ref).max(axis=1)
    assert err[-20:].max() < 0.02  # settled within 2 cm over the last second
    overshoot = sign * (xs[:, axis] - ref[axis])
    assert overshoot.max() < 0.03  # well damped
    assert_within_bounds(us)


#: A plant the controller does not know: lags 30 % slower / 20 % faster, gains off by 10 %, other drag.
PLANT = ModelParams(tau_roll=0.26, tau_pitch=0.16, gain_roll=0.9, gain_pitch=1.1, drag=(0.15, 0.06, 0.3))
SUBSTEPS = 12  # 240 Hz within each 20 Hz control step
F_PLANT = discrete_model(P.dt / SUBSTEPS, PLANT)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_metre_step_settles_on_a_plant_that_differs_from_the_model(nmpc, axis, sign):
    nmpc.reset()
    ref = START[:3].copy()
    ref[axis] += sign
    x, applied, xs, us = START.copy(), np.r_[GRAVITY, 0.0, 0.0], [], []
    for _ in range(100):  # 5 s
        res = nmpc.solve(x, ref, None, yaw=0.3)
        assert res.ok, res.status
        for _ in range(SUBSTEPS):
            x = np.asarray(F_PLANT(x, applied, 0.3)).ravel()
        applied = np.array([res.thrust, res.roll_cmd, res.pitch_cmd])  # reaches the plant a step late
        xs.append(x)
        us.append(applied)
    xs = np.array(xs)
    err = np.abs(xs[:, :3] - ref).max(axis=1)
    assert err[60:].max() < 0.02  # within 2 cm from 3 s on
    assert (sign * (xs[:, axis] - ref[axis])).max() < 0.05  # no more than 5 cm overshoot
    assert_within_bounds(np.array(us))


def test_small_step_is_well_damped(nmpc):
    ref = target(0.4, 0, 0)
    xs, _ = closed_loop(nmpc, START, ref, steps=60)
    assert xs[:, 0].max() < 0.4 + 0.01
    assert abs(xs[40, 0] - 0.4) < 0.02  # within 5% after 2 s


def test_hover_at_reference_commands_hover(nmpc):
    nmpc.reset()
    res = nmpc.solve(START, START[:3])
    assert res.ok
    assert res.thrust == pytest.approx(GRAVITY, abs=1e-3)
    assert abs(res.roll_cmd) < 1e-4 and abs(res.pitch_cmd) < 1e-4


@pytest.mark.parametrize(
    ("yaw", "roll_sign", "pitch_sign"),
    [(0.0, 0, +1), (math.pi / 2, +1, 0), (math.pi, 0, -1), (-math.pi / 2, -1, 0)],
)
def test_reference_in_world_x_gives_heading_frame_command(nmpc, yaw, roll_sign, pitch_sign):
    """A target along world +x: nose-down pitch when facing +x, right roll when facing +y, ..."""
    nmpc.reset()
    res = nmpc.solve(START, target(1.0, 0, 0), yaw=yaw)
    assert res.ok
    for value, sign in ((res.roll_cmd, roll_sign), (res.pitch_cmd, pitch_sign)):
        if sign == 0:
            assert abs(value) < 1e-4
        else:
            assert sign * value > 0.05


def test_closed_loop_with_yaw_reaches_target(nmpc):
    ref = target(1.0, -0.5, 0.3)
    xs, us = closed_loop(nmpc, START, ref, steps=80, yaw=2.0)
    assert np.abs(xs[-1, :3] - ref).max() < 0.02
    assert_within_bounds(us)


def test_velocity_reference_is_tracked(nmpc):
    v_ref = np.array([0.3, 0.0, 0.0])
    nmpc.reset()
    x = START.copy()
    for k in range(100):
        res = nmpc.solve(x, START[:3] + v_ref * k * P.dt, v_ref)
        assert res.ok
        x = np.asarray(F(x, [res.thrust, res.roll_cmd, res.pitch_cmd], 0.0)).ravel()
    np.testing.assert_allclose(x[3:6], v_ref, atol=0.01)
    assert abs(x[0] - (START[0] + v_ref[0] * 99 * P.dt)) < 0.05


@pytest.mark.parametrize("solver", ["sqp", "fatrop", "ipopt"])
def test_converged_solvers_agree_with_rti(nmpc, solver):
    other = Nmpc(P, solver=solver)
    ref = target(0.4, -0.3, 0.2)
    xs_rti, _ = closed_loop(nmpc, START, ref, steps=40, yaw=0.5)
    xs_other, _ = closed_loop(other, START, ref, steps=40, yaw=0.5)
    assert np.abs(xs_rti[:, :3] - xs_other[:, :3]).max() < 2e-3


def test_short_horizon_is_valid():
    short = Nmpc(NmpcParams(horizon=15), solver="rti")
    xs, us = closed_loop(short, START, target(1.0, 0, 0), steps=100)
    assert abs(xs[-1, 0] - 1.0) < 0.02
    assert_within_bounds(us)


@pytest.mark.parametrize(
    "bad_state",
    [np.full(8, np.nan), np.r_[0, 0, np.inf, 0, 0, 0, 0, 0], np.zeros(5), "not a state"],
)
def test_bad_state_gives_safe_hover_without_raising(nmpc, bad_state):
    nmpc.reset()
    res = nmpc.solve(bad_state, START[:3])
    assert not res.ok
    assert (res.roll_cmd, res.pitch_cmd, res.thrust) == (0.0, 0.0, GRAVITY)
    assert "hover" in res.status


def test_failure_after_good_solve_holds_previous_plan_then_levels(nmpc):
    nmpc.reset()
    good = nmpc.solve(START, target(1.0, 0, 0))
    assert good.ok
    plan = [nmpc.solve(np.full(8, np.nan), START[:3]) for _ in range(P.fallback_steps + 2)]
    assert all(not r.ok for r in plan)
    assert all("previous plan" in r.status for r in plan[: P.fallback_steps])
    assert plan[0].pitch_cmd != 0.0  # the plan's next input, not a jump to level
    assert abs(plan[0].pitch_cmd - good.pitch_cmd) <= P.tilt_rate_max + 1e-9
    last = plan[-1]  # the state is NaN: nothing to hold a position against
    assert (last.roll_cmd, last.pitch_cmd, last.thrust) == (0.0, 0.0, GRAVITY)
    # and it recovers on the next good state, starting from the command it last gave
    res = nmpc.solve(START, START[:3])
    assert res.ok and abs(res.pitch_cmd) <= P.tilt_rate_max + 1e-9


def test_nan_reference_is_a_failure_not_an_exception(nmpc):
    res = nmpc.solve(START, [np.nan, 0, 0])
    assert not res.ok


def test_late_solve_is_reported_and_holds(nmpc):
    late = Nmpc(NmpcParams(time_budget_s=0.0), solver="rti")
    res = late.solve(START, target(1, 0, 0))
    assert not res.ok and res.status.startswith("late")
    assert "position hold" in res.status  # no previous plan yet: the PD hold flies towards the set point
    assert res.pitch_cmd > 0.0 and abs(res.roll_cmd) < 1e-9


@pytest.mark.parametrize(
    "bad",
    [
        {"horizon": 0},
        {"dt": 0.0},
        {"thrust_max": 9.0},
        {"tilt_rate_max": 0.0},
        {"q_position": (1.0, -1.0, 1.0)},
        {"r_rate": (0.0, 1.0, 1.0)},
    ],
)
def test_invalid_params_are_rejected_at_construction(bad):
    with pytest.raises(ValueError, match="invalid NmpcParams"):
        Nmpc(dataclasses.replace(P, **bad))


def test_unknown_solver_is_rejected_at_construction():
    with pytest.raises(ValueError, match="unknown NMPC solver"):
        Nmpc(P, solver="nope")


def test_yaw_controller_turns_the_short_way():
    yc = YawController(gain=1.5, max_rate=0.8)
    # from 3.1 to -3.1 is +0.083 rad across ±π, not -6.2 rad
    assert yc.rate(3.1, -3.1) == pytest.approx(1.5 * (2 * math.pi - 6.2))
    assert yc.rate(-3.1, 3.1) == pytest.approx(-1.5 * (2 * math.pi - 6.2))
    assert yc.rate(0.0, 3.0) == 0.8  # rate-limited
    assert yc.rate(0.0, -3.0) == -0.8
    assert yc.rate(0.0, float("nan")) == 0.0


def test_yaw_prediction_stops_at_the_reference_and_wraps():
    yc = YawController(gain=1.5, max_rate=0.8)
    psi = yc.predict(0.0, 0.3, 40, 0.05)
    assert psi[0] == 0.0 and np.all(np.diff(psi) >= 0)
    assert psi[-1] == pytest.approx(0.3, abs=0.02) and psi.max() <= 0.3 + 1e-12  # exp. approach
    fast = yc.predict(0.0, 3.0, 10, 0.05)
    np.testing.assert_allclose(np.diff(fast), 0.8 * 0.05)  # rate-limited
    across = yc.predict(3.1, -3.1, 40, 0.05)  # the short way: up through +π
    assert across[-1] > 3.1 and across[-1] == pytest.approx(2 * math.pi - 3.1, abs=0.01)


def test_yaw_trajectory_matches_constant_rate_form(nmpc):
    nmpc.reset()
    a = nmpc.solve(START, target(0.5, 0.2, 0), yaw=0.4, yaw_rate=0.3)
    nmpc.reset()
    b = nmpc.solve(START, target(0.5, 0.2, 0), yaw_trajectory=0.4 + 0.3 * P.dt * np.arange(P.horizon))
    assert (a.roll_cmd, a.pitch_cmd, a.thrust) == pytest.approx(
        (b.roll_cmd, b.pitch_cmd, b.thrust), abs=1e-12
    )
    nmpc.reset()
    bad = nmpc.solve(START, target(0.5, 0, 0), yaw_trajectory=np.zeros(3))
    assert not bad.ok


def test_controller_gives_paper_command():
    ctrl = Controller(P, yaw=YawController(gain=1.0, max_rate=0.5))
    cmd = ctrl.command(START, 0.0, target(0.5, 0, 0), reference_yaw=0.2)
    assert cmd.ok
    assert cmd.yaw_rate == pytest.approx(0.2)
    assert cmd.pitch > 0.05
    # the predicted turn towards +y puts world +x to the right: a little right roll anticipates it
    assert 0 < cmd.roll < 0.05
    bad = ctrl.command(START, float("nan"), START[:3], reference_yaw=0.0)
    assert not bad.ok
