"""The numpy rigid body against PyBullet's own step, and against closed-form motions."""

import math

import numpy as np
import pybullet as p
import pytest

from flie_bt.backends.pybullet.flight_controller import FlightController
from flie_bt.backends.pybullet.rigid_body import RigidBody
from flie_bt.backends.pybullet.vehicle import Quadrotor, VehicleParams

DT = 1.0 / 240.0
G = 9.81


@pytest.fixture
def client():
    c = p.connect(p.DIRECT)
    p.setGravity(0, 0, -G, physicsClientId=c)
    p.setTimeStep(DT, physicsClientId=c)
    yield c
    p.disconnect(physicsClientId=c)


def _command(t):
    return 0.2 * math.sin(t), 0.15 * math.cos(1.3 * t), 0.4, G + 0.5 * math.sin(2 * t)


def test_a_manoeuvring_flight_matches_pybullet_stepping_it(client):
    """10 s of rolling, pitching, yawing and climbing under the flight controller: the same trajectory."""
    prm = VehicleParams(thrust_coefficients=(8.5e-6, 8.4e-6, 8.6e-6, 8.5e-6))  # unequal: torques too
    hover = np.sqrt(prm.mass * G / 4 / np.array(prm.thrust_coefficients))
    wind = (0.3, -0.2, 0.1)
    runs = []
    for engine in ("pybullet", "numpy"):
        q = Quadrotor(client, prm, position=np.array([0.0, 0.0, 10.0]), yaw=0.3)
        q.motor_speeds = hover
        fc = FlightController(prm)
        for k in range(2400):
            fc.command(*_command(k * DT))
            if engine == "pybullet":
                s = q.read()
                q.apply(fc.update(s, DT), DT, s)
                p.applyExternalForce(
                    q.body, -1, wind, s.position.tolist(), p.WORLD_FRAME, physicsClientId=client
                )
                p.stepSimulation(physicsClientId=client)
            else:
                rb = q.rigid
                q.integrate(fc.motor_commands(*rb.roll_pitch(), *rb.rates, DT), DT, wind)
        runs.append(q.read() if engine == "pybullet" else q.rigid.state())
        p.removeBody(q.body, physicsClientId=client)
    bullet, numpy_ = runs
    assert np.linalg.norm(bullet.position - [0.0, 0.0, 10.0]) > 5.0  # it went somewhere
    np.testing.assert_allclose(numpy_.position, bullet.position, atol=1e-9)
    np.testing.assert_allclose(numpy_.velocity, bullet.velocity, atol=1e-9)
    np.testing.assert_allclose(numpy_.rotation, bullet.rotation, atol=1e-9)
    np.testing.assert_allclose(numpy_.body_rates, bullet.body_rates, atol=1e-9)


def test_free_fall_is_semi_implicit_euler():
    body = RigidBody(1.5, (0.02, 0.02, 0.035), gravity=G)
    body.set((0.0, 0.0, 10.0), (0.0, 0.0, 0.0, 1.0), velocity=(1.0, 0.0, 0.0))
    n = 240
    for _ in range(n):
        body.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), DT)
    assert body.velocity[2] == pytest.approx(-G * n * DT)
    assert body.position[2] == pytest.approx(10.0 - G * DT * DT * n * (n + 1) / 2)
    assert body.position[0] == pytest.approx(1.0)


def test_linear_drag_acts_in_body_axes():
    """Yawed by 90°, the body's x drag (weak) acts along world y and its y drag (strong) along world x."""
    body = RigidBody(2.0, (0.02, 0.02, 0.035), gravity=0.0)
    body.set((0, 0, 0), (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)), velocity=(1.0, 1.0, 0.0))
    for _ in range(240):
        body.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.2, 1.0, 0.0), DT)
    assert body.velocity[0] == pytest.approx(math.exp(-0.5), rel=0.01)  # 1.0 N/(m/s) / 2 kg
    assert body.velocity[1] == pytest.approx(math.exp(-0.1), rel=0.01)


def test_torque_free_spin_keeps_its_momentum_and_a_unit_quaternion():
    """1 s of a spin about two axes of an asymmetric body: the rates precess (ω × Jω), the world-frame
    angular momentum and the energy stay (to the explicit scheme's first order), R stays a rotation."""
    inertia = np.array([0.02, 0.03, 0.05])
    body = RigidBody(1.0, tuple(inertia), gravity=0.0)
    body.set((0, 0, 0), (0, 0, 0, 1), rates=(1.0, 0.0, 0.5))

    def momentum():
        return body.state().rotation @ (inertia * body.rates)

    l0, e0 = momentum(), float(inertia @ np.square(body.rates)) / 2
    for _ in range(240):
        body.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), DT)
    assert body.rates[1] > 0.3  # the intermediate axis picks up rate
    np.testing.assert_allclose(momentum(), l0, atol=1e-4)
    assert float(inertia @ np.square(body.rates)) / 2 == pytest.approx(e0, rel=2e-3)
    assert math.fsum(v * v for v in body.quaternion) == pytest.approx(1.0, abs=1e-12)
    rot = body.state().rotation
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def test_state_round_trips_through_pybullet(client):
    """push() then read() and pull() give back the same pose, velocity and body rates."""
    q = Quadrotor(client, position=np.array([1.0, 2.0, 3.0]))
    q.rigid.set(
        (1.0, 2.0, 3.0), p.getQuaternionFromEuler([0.1, -0.2, 0.7]), (0.5, -0.1, 0.2), (0.3, -0.4, 0.5)
    )
    expected = q.rigid.state()
    q.push()
    got = q.read()
    np.testing.assert_allclose(got.position, expected.position, atol=1e-12)
    np.testing.assert_allclose(got.rotation, expected.rotation, atol=1e-9)
    np.testing.assert_allclose(got.velocity, expected.velocity, atol=1e-12)
    np.testing.assert_allclose(got.body_rates, expected.body_rates, atol=1e-9)
    q.rigid.set((0, 0, 0), (0, 0, 0, 1))
    q.pull()
    np.testing.assert_allclose(q.rigid.state().body_rates, expected.body_rates, atol=1e-9)
