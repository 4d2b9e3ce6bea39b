"""An emulated PixHawk attitude loop: it tracks u = [φ, θ, ψ̇, T] and mixes motor commands.

Cascade as in PX4's multicopter attitude and rate controllers: an outer P loop on roll and pitch gives
Euler-rate setpoints (plus the commanded yaw rate), converted to body rates; an inner PI rate loop gives
the torque demand (with the gyroscopic term); the mixer solves for the four motor thrusts that give the
collective thrust ``mass · T`` and that torque, clips them to the motors' range and converts them to
motor speeds. The outer gain sets the closed-loop attitude time constant the NMPC model assumes
(τ ≈ 0.2 s, K = 1, see ``tests/test_pybullet_vehicle.py`` for the identification).

``T`` is the mass-normalised thrust along body z (m/s², hover = g), as in the NMPC model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.backends.pybullet.vehicle import MOTOR_YAW_SIGN, RigidState, VehicleParams


@dataclass(frozen=True)
class FlightControllerParams:
    """Gains and limits of the emulated attitude loop (tuned against the NMPC's τ = 0.2 s)."""

    attitude_gain: float = 5.0  # 1/s: Euler-rate setpoint per rad of roll/pitch error
    rate_gain: tuple[float, float, float] = (20.0, 20.0, 8.0)  # 1/s: angular acceleration per rad/s error
    rate_integral: tuple[float, float, float] = (2.0, 2.0, 1.0)  # 1/s²
    max_tilt: float = 0.6  # rad: attitude setpoints are clipped here (the NMPC keeps to 0.4)
    max_rate: tuple[float, float, float] = (3.0, 3.0, 1.5)  # rad/s
    max_thrust: float = 20.0  # m/s², mass-normalised collective limit


class FlightController:
    """Attitude + rate loop and mixer for one :class:`~flie_bt.backends.pybullet.vehicle.Quadrotor`."""

    def __init__(
        self,
        vehicle: VehicleParams = VehicleParams(),  # noqa: B008
        params: FlightControllerParams = FlightControllerParams(),
    ) -> None:
        self.vehicle = vehicle
        self.params = params
        # The FC knows only the nominal (mean) coefficients, as a real one does.
        self._kf = float(np.mean(vehicle.thrust_coefficients))
        km = float(np.mean(vehicle.yaw_torque_coefficients))
        pos = vehicle.motor_positions
        mix = np.vstack([np.ones(4), pos[:, 1], -pos[:, 0], MOTOR_YAW_SIGN * km / self._kf])
        self._unmix = tuple(tuple(float(v) for v in row) for row in np.linalg.inv(mix))  # wrench -> thrusts
        self._f_max = self._kf * vehicle.max_motor_speed**2
        self._integral = [0.0, 0.0, 0.0]
        self.setpoint = (0.0, 0.0, 0.0, 0.0)  # roll, pitch, yaw rate, thrust (m/s²)
        # per-axis constants as plain floats for the 240 Hz loop: J·Kp, J·Ki, J, rate limits
        jx, jy, jz = (float(j) for j in vehicle.inertia)
        kp, ki = params.rate_gain, params.rate_integral
        self._rate_consts = (jx * kp[0], jy * kp[1], jz * kp[2], jx * ki[0], jy * ki[1], jz * ki[2])
        self._inertia = (jx, jy, jz)
        self._attitude_gain, self._max_rate = float(params.attitude_gain), tuple(params.max_rate)
        self._mass = float(vehicle.mass)

    def command(self, roll: float, pitch: float, yaw_rate: float, thrust: float) -> None:
        """Set u = [φ, θ, ψ̇, T]; held until the next command (the NMPC sends one every 0.05 s)."""
        lim = self.params.max_tilt
        self.setpoint = (
            float(np.clip(roll, -lim, lim)),
            float(np.clip(pitch, -lim, lim)),
            float(yaw_rate),
            float(np.clip(thrust, 0.0, self.params.max_thrust)),
        )

    def reset(self) -> None:
        """Clear the integrators and the setpoint (on arming)."""
        self._integral = [0.0, 0.0, 0.0]
        self.setpoint = (0.0, 0.0, 0.0, 0.0)

    def update(self, state: RigidState, dt: float) -> np.ndarray:
        """One controller step: motor-speed commands (rad/s, (4,)) for the current true attitude and rates.

        A PixHawk runs its attitude loop on its own IMU, which is why this reads the true attitude.
        """
        roll, pitch, _ = state.rpy
        p_, q_, r_ = (float(x) for x in state.body_rates)
        return np.array(self.motor_commands(roll, pitch, p_, q_, r_, dt))

    def motor_commands(
        self, roll: float, pitch: float, p_: float, q_: float, r_: float, dt: float
    ) -> tuple[float, float, float, float]:
        """:meth:`update` on plain floats: roll, pitch and body rates in, four motor speeds out.

        Scalar arithmetic on purpose: it runs at the physics rate, where numpy's per-call cost dominates.
        """
        # outer loop: roll/pitch errors -> Euler rates -> body rates (ZYX: ω = W(φ, θ) [φ̇, θ̇, ψ̇]), clipped
        roll_ref, pitch_ref, yaw_rate, _ = self.setpoint
        k = self._attitude_gain
        d_roll, d_pitch = k * (roll_ref - roll), k * (pitch_ref - pitch)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        m0, m1, m2 = self._max_rate
        e0 = max(-m0, min(m0, d_roll - sp * yaw_rate)) - p_
        e1 = max(-m1, min(m1, cr * d_pitch + sr * cp * yaw_rate)) - q_
        e2 = max(-m2, min(m2, -sr * d_pitch + cr * cp * yaw_rate)) - r_
        i0, i1, i2 = self._integral
        i0 = max(-0.5, min(0.5, i0 + e0 * dt))
        i1 = max(-0.5, min(0.5, i1 + e1 * dt))
        i2 = max(-0.5, min(0.5, i2 + e2 * dt))
        self._integral = [i0, i1, i2]
        kp0, kp1, kp2, ki0, ki1, ki2 = self._rate_consts
        jx, jy, jz = self._inertia
        # J (Kp e + Ki ∫e) + ω × Jω
        tx = kp0 * e0 + ki0 * i0 + q_ * r_ * (jz - jy)
        ty = kp1 * e1 + ki1 * i1 + r_ * p_ * (jx - jz)
        tz = kp2 * e2 + ki2 * i2 + p_ * q_ * (jy - jx)
        collective = self._mass * self.setpoint[3]
        f_max, kf = self._f_max, self._kf
        u0, u1, u2, u3 = self._unmix
        f0 = min(max(u0[0] * collective + u0[1] * tx + u0[2] * ty + u0[3] * tz, 0.0), f_max)
        f1 = min(max(u1[0] * collective + u1[1] * tx + u1[2] * ty + u1[3] * tz, 0.0), f_max)
        f2 = min(max(u2[0] * collective + u2[1] * tx + u2[2] * ty + u2[3] * tz, 0.0), f_max)
        f3 = min(max(u3[0] * collective + u3[1] * tx + u3[2] * ty + u3[3] * tz, 0.0), f_max)
        sqrt = math.sqrt
        return sqrt(f0 / kf), sqrt(f1 / kf), sqrt(f2 / kf), sqrt(f3 / kf)
