"""The LTU model against hand-derived values: equilibrium, thrust direction, drag, attitude lag."""

import math

import numpy as np
import pytest

from flie_bt.control.model import GRAVITY, ModelParams, continuous_dynamics, discrete_model, step
from flie_bt.perception.camera import rotation_rpy

DT = 0.05


def _xdot(x, u, yaw=0.0):
    return np.asarray(continuous_dynamics(np.asarray(x, float), np.asarray(u, float), yaw)).ravel()


def test_hover_equilibrium_stays_put():
    x = np.array([1.0, -2.0, 3.0, 0, 0, 0, 0, 0])
    for _ in range(40):
        x = step(x, [GRAVITY, 0.0, 0.0], 0.7, DT)
    np.testing.assert_allclose(x, [1.0, -2.0, 3.0, 0, 0, 0, 0, 0], atol=1e-12)


def test_thrust_direction_is_third_column_of_rotation_rpy():
    roll, pitch, yaw, thrust = 0.2, -0.3, 1.1, 11.0
    xd = _xdot([0, 0, 0, 0, 0, 0, roll, pitch], [thrust, roll, pitch], yaw)
    expected = thrust * rotation_rpy(roll, pitch, yaw)[:, 2] - [0, 0, GRAVITY]
    np.testing.assert_allclose(xd[3:6], expected, atol=1e-12)
    # and the hand-written components
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    np.testing.assert_allclose(
        xd[3:6],
        [thrust * (cy * sp * cr + sy * sr), thrust * (sy * sp * cr - cy * sr), thrust * cp * cr - GRAVITY],
    )


@pytest.mark.parametrize(
    ("roll", "pitch", "yaw", "axis", "sign"),
    [
        (0.0, 0.2, 0.0, 0, +1),  # +pitch (nose down, FLU) accelerates forward
        (0.2, 0.0, 0.0, 1, -1),  # +roll accelerates to the right (−y)
        (0.0, 0.2, math.pi / 2, 1, +1),  # heading +y: forward is world +y
        (0.2, 0.0, math.pi / 2, 0, +1),  # heading +y: right is world +x
    ],
)
def test_tilt_accelerates_the_right_way(roll, pitch, yaw, axis, sign):
    xd = _xdot([0, 0, 0, 0, 0, 0, roll, pitch], [GRAVITY, roll, pitch], yaw)
    assert sign * xd[3 + axis] > 0.5
    other = 1 - axis
    assert abs(xd[3 + other]) < 1e-9


def test_drag_decays_velocity_exponentially():
    params = ModelParams()
    x = np.array([0, 0, 0, 1.0, -2.0, 0.5, 0, 0])
    # level attitude, thrust compensating gravity: only drag acts
    xn = step(x, [GRAVITY, 0, 0], 0.0, DT, params)
    expected_v = x[3:6] * np.exp(-np.array(params.drag) * DT)
    np.testing.assert_allclose(xn[3:6], expected_v, rtol=1e-8)
    expected_p = x[3:6] * (1 - np.exp(-np.array(params.drag) * DT)) / np.array(params.drag)
    np.testing.assert_allclose(xn[0:3], expected_p, rtol=1e-8)


def test_attitude_first_order_lag():
    params = ModelParams(tau_roll=0.2, tau_pitch=0.4, gain_roll=1.0, gain_pitch=0.5)
    x = np.zeros(8)
    xn = step(x, [GRAVITY, 0.3, 0.3], 0.0, DT, params)
    np.testing.assert_allclose(xn[6], 0.3 * (1 - math.exp(-DT / 0.2)), rtol=1e-4)  # RK4 vs exact
    np.testing.assert_allclose(xn[7], 0.5 * 0.3 * (1 - math.exp(-DT / 0.4)), rtol=1e-4)


def test_discrete_model_function_matches_step():
    rng = np.random.default_rng(3)
    x = rng.normal(size=8) * [1, 1, 1, 0.5, 0.5, 0.5, 0.2, 0.2]
    u = np.array([10.5, 0.1, -0.2])
    f = discrete_model(DT)
    np.testing.assert_allclose(np.asarray(f(x, u, 0.4)).ravel(), step(x, u, 0.4, DT), atol=1e-12)
