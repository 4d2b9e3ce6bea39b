"""The NMPC fallback's PD position hold, closed-loop on the LTU model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.control.hold import HoldGains, hold_command
from flie_bt.control.model import GRAVITY, ModelParams, step
from flie_bt.control.nmpc import Nmpc, NmpcParams

DT = 0.05


def fly(x0: np.ndarray, setpoint: np.ndarray, yaw: float, seconds: float) -> np.ndarray:
    """Close the loop on the model; the state trajectory (one row per control step)."""
    x, out = np.asarray(x0, dtype=float), []
    for _ in range(round(seconds / DT)):
        roll, pitch, thrust = hold_command(x, setpoint, yaw)
        x = step(x, np.array([thrust, roll, pitch]), yaw, DT, ModelParams())
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_hold_stops_a_moving_vehicle_and_returns_to_the_set_point(yaw):
    setpoint = np.array([0.0, 0.0, 1.5])
    x0 = np.array([0.0, 0.0, 1.5, 1.0, -0.5, 0.2, 0.0, 0.0])  # 1.1 m/s away from the set point
    path = fly(x0, setpoint, yaw, 15.0)
    excursion = np.max(np.linalg.norm(path[:, :3] - setpoint, axis=1))
    assert excursion < 1.0  # stopped within a metre
    assert np.linalg.norm(path[-1, :3] - setpoint) < 0.02
    assert np.linalg.norm(path[-1, 3:6]) < 0.02
    assert np.max(np.abs(path[:, 6:8])) <= HoldGains().tilt_max + 1e-9


def test_hold_from_an_offset_is_damped():
    setpoint = np.array([1.0, 0.0, 1.0])
    path = fly(np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0]), setpoint, 0.0, 12.0)
    overshoot = np.max(path[:, 0]) - setpoint[0]
    assert overshoot < 0.1
    assert abs(path[-1, 0] - 1.0) < 0.01 and abs(path[-1, 2] - 1.0) < 0.01


def test_the_response_does_not_depend_on_the_heading():
    x0 = np.array([0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    a = fly(x0, np.array([0.0, 0.0, 1.0]), 0.0, 3.0)
    b = fly(x0, np.array([0.0, 0.0, 1.0]), 2.0, 3.0)
    assert np.allclose(a[:, :6], b[:, :6], atol=1e-4)  # up to the tilt coupling of the Euler angles


def test_hover_at_the_set_point_is_level_at_hover_thrust():
    roll, pitch, thrust = hold_command(np.array([1, 2, 3, 0, 0, 0, 0, 0.0]), np.array([1, 2, 3.0]), 0.7)
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert thrust == pytest.approx(GRAVITY)


def test_the_signs_follow_the_model():
    # ψ = 0: a set point ahead (+x) pitches positive, one to the left (+y) rolls negative (control/model.py)
    _, pitch, _ = hold_command(np.array([0, 0, 1, 0, 0, 0, 0, 0.0]), np.array([1, 0, 1.0]), 0.0)
    roll, _, _ = hold_command(np.array([0, 0, 1, 0, 0, 0, 0, 0.0]), np.array([0, 1, 1.0]), 0.0)
    assert pitch > 0 and roll < 0


@pytest.mark.parametrize(
    "state, setpoint, yaw",
    [
        (np.full(8, np.nan), np.zeros(3), 0.0),
        (np.zeros(8), np.array([np.inf, 0, 0]), 0.0),
        (np.zeros(8), np.zeros(3), math.nan),
    ],
)
def test_nothing_to_hold_against_is_none(state, setpoint, yaw):
    assert hold_command(state, setpoint, yaw) is None


def test_a_far_set_point_is_limited_in_tilt_and_thrust():
    gains = HoldGains()
    roll, pitch, thrust = hold_command(np.zeros(8), np.array([100.0, -100.0, 100.0]), 0.3)
    assert abs(roll) <= gains.tilt_max and abs(pitch) <= gains.tilt_max
    assert gains.thrust_min <= thrust <= gains.thrust_max


def test_the_nmpc_falls_back_to_the_hold_once_its_plan_is_used_up():
    nmpc = Nmpc(NmpcParams(horizon=15), solver="rti")
    x = np.array([0.0, 0.0, 1.5, 0.6, 0.0, 0.0, 0.0, 0.0])
    setpoint = np.array([0.0, 0.0, 1.5])
    assert nmpc.solve(x, setpoint).ok
    steps = nmpc.params.fallback_steps
    results = [nmpc.fallback("injected failure", x, setpoint, 0.0) for _ in range(steps + 1)]
    assert all("previous plan" in r.status for r in results[:steps])
    last = results[-1]
    assert "position hold" in last.status and not last.ok
    expected = hold_command(x, setpoint, 0.0, nmpc.params.hold)
    assert (last.roll_cmd, last.pitch_cmd, last.thrust) == pytest.approx(expected)
    assert last.pitch_cmd < 0  # moving along +x past the set point: brake
