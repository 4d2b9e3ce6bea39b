"""The rigid-body quadrotor alone: motor lag, thrust and yaw-torque coefficients, drag, motor layout."""

import math

import numpy as np
import pybullet as p
import pytest

from flie_bt.backends.pybullet.vehicle import Quadrotor, VehicleParams

DT = 1.0 / 240.0


@pytest.fixture
def client():
    c = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=c)
    p.setTimeStep(DT, physicsClientId=c)
    yield c
    p.disconnect(physicsClientId=c)


def run(client, q, cmd, seconds):
    for _ in range(round(seconds / DT)):
        q.apply(cmd, DT)
        p.stepSimulation(physicsClientId=client)
    return q.read()


def test_motor_speed_follows_a_first_order_lag(client):
    q = Quadrotor(client, position=np.array([0, 0, 5.0]))
    prm = q.params
    cmd = np.full(4, 500.0)
    run(client, q, cmd, 5 * DT)
    np.testing.assert_allclose(q.motor_speeds, 500.0 * (1 - math.exp(-5 * DT / prm.motor_time_constant)))


def test_equal_motors_at_hover_speed_balance_gravity(client):
    prm = VehicleParams()
    q = Quadrotor(client, prm, position=np.array([0, 0, 5.0]))
    hover = math.sqrt(prm.mass * 9.81 / 4 / prm.thrust_coefficients[0])
    q.motor_speeds = np.full(4, hover)
    s = run(client, q, np.full(4, hover), 1.0)
    assert abs(s.position[2] - 5.0) < 1e-3
    np.testing.assert_allclose(s.body_rates, 0.0, atol=1e-9)
    np.testing.assert_allclose(q.motor_forces().sum(), prm.mass * 9.81)


def test_motor_layout_and_yaw_torque_signs(client):
    prm = VehicleParams()
    q = Quadrotor(client, prm, position=np.array([0, 0, 5.0]))
    hover = math.sqrt(prm.mass * 9.81 / 4 / prm.thrust_coefficients[0])
    # Faster front motors (0: front-right, 2: front-left) pitch the nose up: negative body pitch rate.
    cmd = np.array([hover * 1.02, hover, hover * 1.02, hover])
    q.motor_speeds = cmd.copy()
    s = run(client, q, cmd, 0.1)
    assert s.body_rates[1] < -0.05
    q.reset(np.array([0, 0, 5.0]), 0.0)
    # Motors 2 and 3 react counter-clockwise on the body: faster 2+3 yaw it to +z.
    cmd = np.array([hover, hover, hover * 1.05, hover * 1.05])
    q.motor_speeds = cmd.copy()
    s = run(client, q, cmd, 0.1)
    assert s.body_rates[2] > 0.01
    assert abs(s.body_rates[0]) < 1e-6 and abs(s.body_rates[1]) < 1e-6


def test_linear_drag_decays_velocity(client):
    prm = VehicleParams()
    q = Quadrotor(client, prm, position=np.array([0, 0, 5.0]))
    hover = math.sqrt(prm.mass * 9.81 / 4 / prm.thrust_coefficients[0])
    q.motor_speeds = np.full(4, hover)
    p.resetBaseVelocity(q.body, [1.0, 0.0, 0.0], [0, 0, 0], physicsClientId=client)
    s = run(client, q, np.full(4, hover), 1.0)
    assert s.velocity[0] == pytest.approx(math.exp(-prm.drag[0]), rel=0.01)
