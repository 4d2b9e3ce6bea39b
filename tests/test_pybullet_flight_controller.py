"""The emulated attitude loop on the simulated quadrotor: hover, steps, and the NMPC model's fit.

The identification test is the issue's acceptance check: τ, K and the drag terms identified from step
responses of the simulated vehicle match the NMPC's parameters within 25 %. Every test runs twice: with
PyBullet stepping the body and with the numpy integrator (the backend's ``physics: pybullet | numpy``).
"""

import math

import numpy as np
import pybullet as p
import pytest
from scipy.optimize import curve_fit

from flie_bt.backends.pybullet.flight_controller import FlightController
from flie_bt.backends.pybullet.vehicle import Quadrotor, VehicleParams
from flie_bt.control.nmpc import NmpcParams

DT = 1.0 / 240.0
G = 9.81


ENGINES = ("pybullet", "numpy")


class Rig:
    """A quadrotor in free space (no ground) under the flight controller, spun up at hover."""

    def __init__(self, params: VehicleParams = VehicleParams(), engine: str = "pybullet"):  # noqa: B008
        self.engine = engine
        self.client = p.connect(p.DIRECT)
        p.setGravity(0, 0, -G, physicsClientId=self.client)
        p.setTimeStep(DT, physicsClientId=self.client)
        self.vehicle = Quadrotor(self.client, params, position=np.array([0.0, 0.0, 10.0]))
        self.fc = FlightController(params)
        kf = np.array(params.thrust_coefficients)
        self.vehicle.motor_speeds = np.sqrt(params.mass * G / 4 / kf)

    def kick(self, velocity):
        """Set the body's velocity (m/s, world)."""
        p.resetBaseVelocity(self.vehicle.body, list(velocity), [0, 0, 0], physicsClientId=self.client)
        self.vehicle.pull()

    def run(self, seconds, command):
        """Fly ``command(t) -> (roll, pitch, yaw_rate, thrust)``; log rows t, roll, pitch, yaw, p, v."""
        rows = []
        for k in range(round(seconds / DT)):
            self.fc.command(*command(k * DT))
            if self.engine == "pybullet":
                s = self.vehicle.read()
                self.vehicle.apply(self.fc.update(s, DT), DT, s)
                p.stepSimulation(physicsClientId=self.client)
                s = self.vehicle.read()
            else:
                rb = self.vehicle.rigid
                self.vehicle.integrate(self.fc.motor_commands(*rb.roll_pitch(), *rb.rates, DT), DT)
                s = rb.state()
            rows.append([(k + 1) * DT, *s.rpy, *s.position, *s.velocity])
        return np.array(rows)

    def close(self):
        p.disconnect(physicsClientId=self.client)


@pytest.fixture(params=ENGINES)
def rig(request):
    r = Rig(engine=request.param)
    yield r
    r.close()


def hover(_t):
    return (0.0, 0.0, 0.0, G)


def test_hover_holds_altitude_and_attitude(rig):
    log = rig.run(4.0, hover)
    assert np.max(np.abs(log[:, 6] - 10.0)) < 0.01
    assert np.max(np.abs(log[:, 1:4])) < 1e-3
    assert np.max(np.abs(log[:, 4:6])) < 1e-3


@pytest.mark.parametrize(("axis", "sign"), [("roll", -1.0), ("pitch", 1.0)])
def test_tilt_step_settles_and_accelerates_the_right_way(rig, axis, sign):
    angle = 0.15
    cmd = (angle, 0.0) if axis == "roll" else (0.0, angle)
    log = rig.run(1.5, lambda t: (*cmd, 0.0, G / math.cos(angle)))
    column = 1 if axis == "roll" else 2
    assert log[-1, column] == pytest.approx(angle, abs=0.005)
    assert np.max(log[:, column]) < angle * 1.1  # no large overshoot
    # Positive roll accelerates along −y, positive pitch along +x (FLU body, ZYX Euler).
    lateral = log[-1, 8] if axis == "roll" else log[-1, 7]
    assert sign * lateral > 0.5
    assert abs(log[-1, 9]) < 0.1  # altitude held while tilted (thrust compensated)


def test_thrust_step_gives_the_expected_climb_acceleration(rig):
    log = rig.run(1.0, lambda t: (0.0, 0.0, 0.0, G + 1.0))
    # after the motor lag, v̇z = T − g − A_z vz
    late = log[log[:, 0] > 0.3]
    accel = np.gradient(late[:, 9], DT)
    expected = 1.0 - 0.2 * late[:, 9]
    np.testing.assert_allclose(accel, expected, atol=0.05)


def test_yaw_rate_command_is_tracked(rig):
    log = rig.run(2.0, lambda t: (0.0, 0.0, 0.5, G))
    yaw_rate = np.gradient(np.unwrap(log[:, 3]), DT)
    assert np.mean(yaw_rate[log[:, 0] > 1.0]) == pytest.approx(0.5, rel=0.05)


def _first_order(t, gain, tau, step):
    return step * gain * (1.0 - np.exp(-t / tau))


@pytest.mark.parametrize("engine", ENGINES)
def test_identified_attitude_and_drag_match_the_nmpc_model(engine):
    """τ and K from roll and pitch steps; A_x, A_y, A_z from velocity decays — all within 25 %."""
    model = NmpcParams().model
    step = 0.2
    identified = {}
    for axis, column in (("roll", 1), ("pitch", 2)):
        cmd = (step, 0.0) if axis == "roll" else (0.0, step)
        r = Rig(engine=engine)
        log = r.run(1.5, lambda t, cmd=cmd: (*cmd, 0.0, G / math.cos(step)))
        r.close()
        (gain, tau), _ = curve_fit(
            lambda t, k, tau: _first_order(t, k, tau, step), log[:, 0], log[:, column], p0=[1, 0.2]
        )
        identified[axis] = (gain, tau)
    assert identified["roll"][1] == pytest.approx(model.tau_roll, rel=0.25)
    assert identified["pitch"][1] == pytest.approx(model.tau_pitch, rel=0.25)
    assert identified["roll"][0] == pytest.approx(model.gain_roll, rel=0.25)
    assert identified["pitch"][0] == pytest.approx(model.gain_pitch, rel=0.25)

    drag = []
    for i in range(3):
        r = Rig(engine=engine)
        v0 = np.zeros(3)
        v0[i] = 1.0
        r.kick(v0)
        log = r.run(2.0, hover)
        r.close()
        (a,), _ = curve_fit(lambda t, a: np.exp(-a * t), log[:, 0], log[:, 7 + i], p0=[0.1])
        drag.append(a)
    np.testing.assert_allclose(drag, model.drag, rtol=0.25)


@pytest.mark.parametrize("engine", ENGINES)
def test_motor_mismatch_is_absorbed_by_the_rate_loop(engine):
    """Unequal thrust coefficients (a weak motor) must not topple the vehicle: the rate integrator copes."""
    params = VehicleParams(thrust_coefficients=(8.5e-6, 8.5e-6 * 0.95, 8.5e-6, 8.5e-6 * 1.03))
    r = Rig(params, engine)
    log = r.run(4.0, hover)
    r.close()
    assert np.max(np.abs(log[-240:, 1:3])) < 0.02
