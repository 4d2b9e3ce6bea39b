"""The LTU attitude-thrust MAV model the NMPC predicts with (Lindqvist et al.; docs/nmpc.md).

State ``x = [p(3), v(3), φ, θ]`` (world ENU position and velocity, roll and pitch), input
``u = [T, φ_ref, θ_ref]`` with ``T`` the mass-normalised thrust (m/s², hover = g)::

    ṗ = v
    v̇ = R(φ, θ, ψ) [0, 0, T] + [0, 0, −g] − diag(A_x, A_y, A_z) v
    φ̇ = (K_φ φ_ref − φ) / τ_φ,   θ̇ = (K_θ θ_ref − θ) / τ_θ

Rotation convention: ``R`` is the world-from-body ZYX matrix of
:func:`flie_bt.perception.camera.rotation_rpy` (FLU body), so φ and θ are the vehicle's Euler roll
and pitch, i.e. tilts in the *yaw-aligned (heading) frame* — exactly what a PixHawk-like attitude loop
takes. Its third column gives the thrust direction::

    a_x = T (cψ sθ cφ + sψ sφ),  a_y = T (sψ sθ cφ − cψ sφ),  a_z = T cθ cφ

so with ψ = 0 a positive pitch accelerates along +x (nose down in FLU) and a positive roll along −y
(to the right). Yaw ψ is not a state: a separate loop drives it, and the NMPC feeds the predicted yaw
in as a parameter. Drag is world-frame diagonal (rotation-invariant about z because A_x = A_y).

Kept free of the solver so the simulator, the identification test and the NMPC share one definition.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

GRAVITY = 9.81
NX = 8  # [px, py, pz, vx, vy, vz, roll, pitch]
NU = 3  # [thrust, roll_ref, pitch_ref]


@dataclass(frozen=True)
class ModelParams:
    """LTU model values (docs/nmpc.md): first-order attitude lag and linear drag."""

    tau_roll: float = 0.2  # s
    tau_pitch: float = 0.2  # s
    gain_roll: float = 1.0  # K_φ
    gain_pitch: float = 1.0  # K_θ
    drag: tuple[float, float, float] = (0.1, 0.1, 0.2)  # A_x, A_y, A_z (1/s)
    gravity: float = GRAVITY


def continuous_dynamics(x, u, yaw, params: ModelParams = ModelParams()):
    """ẋ = f(x, u; ψ) for casadi symbols or numbers (returns a casadi expression / DM)."""
    vel = x[3:6]
    roll, pitch = x[6], x[7]
    thrust, roll_ref, pitch_ref = u[0], u[1], u[2]
    cr, sr = ca.cos(roll), ca.sin(roll)
    cp, sp = ca.cos(pitch), ca.sin(pitch)
    cy, sy = ca.cos(yaw), ca.sin(yaw)
    ax = thrust * (cy * sp * cr + sy * sr) - params.drag[0] * vel[0]
    ay = thrust * (sy * sp * cr - cy * sr) - params.drag[1] * vel[1]
    az = thrust * cp * cr - params.gravity - params.drag[2] * vel[2]
    droll = (params.gain_roll * roll_ref - roll) / params.tau_roll
    dpitch = (params.gain_pitch * pitch_ref - pitch) / params.tau_pitch
    return ca.vertcat(vel[0], vel[1], vel[2], ax, ay, az, droll, dpitch)


def rk4_step(x, u, yaw, dt: float, params: ModelParams = ModelParams()):
    """One classical RK4 step of length ``dt`` with ``u`` and ``ψ`` held (zero-order hold)."""
    k1 = continuous_dynamics(x, u, yaw, params)
    k2 = continuous_dynamics(x + dt / 2 * k1, u, yaw, params)
    k3 = continuous_dynamics(x + dt / 2 * k2, u, yaw, params)
    k4 = continuous_dynamics(x + dt * k3, u, yaw, params)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def discrete_model(dt: float, params: ModelParams = ModelParams()) -> ca.Function:
    """``F(x, u, yaw) -> x_next``: the RK4-discretised model as a casadi Function (SX, cheap to call)."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    yaw = ca.SX.sym("yaw")
    return ca.Function("F", [x, u, yaw], [rk4_step(x, u, yaw, dt, params)], ["x", "u", "yaw"], ["x_next"])


def step(
    x: np.ndarray,
    u: np.ndarray,
    yaw: float,
    dt: float,
    params: ModelParams = ModelParams(),
) -> np.ndarray:
    """Numpy convenience: advance the model one RK4 step (for tests and simple simulations)."""
    return np.asarray(rk4_step(ca.DM(x), ca.DM(u), yaw, dt, params)).ravel()
