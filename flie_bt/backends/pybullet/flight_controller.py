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
        self._unmix = np.linalg.inv(mix)  # [F, τx, τy, τz] -> motor thrusts
        self._f_max = self._kf * vehicle.max_motor_speed**2
        self._integral = [0.0, 0.0, 0.0]
        self.setpoint = (0.0, 0.0, 0.0, 0.0)  # roll, pitch, yaw rate, thrust (m/s²)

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

    def body_rate_setpoint(self, roll: float, pitch: float) -> tuple[float, float, float]:
        """Body rates that drive roll and pitch to their setpoints and yaw at the commanded rate."""
        roll_ref, pitch_ref, yaw_rate, _ = self.setpoint
        k = self.params.attitude_gain
        d_roll, d_pitch = k * (roll_ref - roll), k * (pitch_ref - pitch)
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        # Euler rates -> body rates (ZYX): ω = W(φ, θ) [φ̇, θ̇, ψ̇].
        w = (d_roll - sp * yaw_rate, cr * d_pitch + sr * cp * yaw_rate, -sr * d_pitch + cr * cp * yaw_rate)
        m = self.params.max_rate
        return tuple(max(-m[i], min(m[i], w[i])) for i in range(3))  # type: ignore[return-value]

    def update(self, state: RigidState, dt: float) -> np.ndarray:
        """One controller step: motor-speed commands (rad/s, (4,)) for the current true attitude and rates.

        A PixHawk runs its attitude loop on its own IMU, which is why this reads the true attitude.
        Scalar arithmetic on purpose: it runs at the physics rate, where numpy's per-call cost dominates.
        """
        roll, pitch, _ = state.rpy
        p_, q_, r_ = (float(x) for x in state.body_rates)
        sp = self.body_rate_setpoint(roll, pitch)
        err = (sp[0] - p_, sp[1] - q_, sp[2] - r_)
        integ = self._integral
        kp, ki, inertia = self.params.rate_gain, self.params.rate_integral, self.vehicle.inertia
        torque = [0.0, 0.0, 0.0]
        for i in range(3):
            integ[i] = max(-0.5, min(0.5, integ[i] + err[i] * dt))
            torque[i] = inertia[i] * (kp[i] * err[i] + ki[i] * integ[i])
        jx, jy, jz = inertia[0] * p_, inertia[1] * q_, inertia[2] * r_
        torque[0] += q_ * jz - r_ * jy  # ω × Jω
        torque[1] += r_ * jx - p_ * jz
        torque[2] += p_ * jy - q_ * jx
        collective = self.vehicle.mass * self.setpoint[3]
        thrusts = self._unmix @ np.array([collective, *torque])
        np.clip(thrusts, 0.0, self._f_max, out=thrusts)
        return np.sqrt(thrusts / self._kf)
