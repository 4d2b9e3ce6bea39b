"""A PD position hold on the attitude-thrust model: what the vehicle flies while the NMPC keeps failing.

The NMPC's first answer to a failed solve is the previous plan's next input; that plan runs out after
a few steps. Level attitude at hover thrust after that would leave the position open-loop (a vehicle
moving at 0.5 m/s coasts for metres on 0.1/s drag), so the fallback is this loop instead — the analogue
of a PixHawk's own position hold. It needs a finite state and set point; without them, level hover is
all that is left.

The desired acceleration is a PD law on the position error plus drag compensation, ``a = k_p (p_ref − p)
− k_d v + A v``, its horizontal part limited to ``g · tan(tilt_max)``; the thrust vector ``a + g e_z``
is then expressed in the heading frame and inverted through the model's
``a = T (cψ sθ cφ + sψ sφ, sψ sθ cφ − cψ sφ, cθ cφ)`` (:mod:`flie_bt.control.model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.control.model import NX, ModelParams


@dataclass(frozen=True)
class HoldGains:
    """PD gains (per axis, 1/s² and 1/s) and the limits of the hold.

    The defaults give ω_n = 1.2 rad/s, ζ = 0.8 on the double integrator: slow enough that the model's
    0.2 s attitude lag leaves the loop well damped (tests/test_hold.py), firm enough to stop a vehicle
    moving at 1 m/s within ~1 m.
    """

    kp: float = 1.44
    kd: float = 1.92
    tilt_max: float = 0.3  # rad
    thrust_min: float = 3.0  # m/s², mass-normalised
    thrust_max: float = 15.5


def hold_command(
    state: np.ndarray,
    setpoint: np.ndarray,
    yaw: float,
    gains: HoldGains | None = None,
    model: ModelParams | None = None,
) -> tuple[float, float, float] | None:
    """``(roll_ref, pitch_ref, thrust)`` that hold ``setpoint`` from ``state`` = [p, v, φ, θ]; None when the
    state, set point or yaw is not finite (nothing to hold against)."""
    gains = gains if gains is not None else HoldGains()
    model = model if model is not None else ModelParams()
    x = np.asarray(state, dtype=float).reshape(NX)
    p_ref = np.asarray(setpoint, dtype=float).reshape(3)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(p_ref)) and math.isfinite(yaw)):
        return None
    pos, vel = x[:3], x[3:6]
    accel = gains.kp * (p_ref - pos) - gains.kd * vel + np.asarray(model.drag, dtype=float) * vel
    limit = model.gravity * math.tan(gains.tilt_max)
    horizontal = float(np.hypot(accel[0], accel[1]))
    if horizontal > limit:
        accel[:2] *= limit / horizontal
    force = accel + np.array([0.0, 0.0, model.gravity])
    force[2] = max(force[2], gains.thrust_min * 0.5)  # never ask for a thrust vector pointing down
    cy, sy = math.cos(yaw), math.sin(yaw)
    fx = cy * force[0] + sy * force[1]  # heading frame: x forward, y left
    fy = -sy * force[0] + cy * force[1]
    fz = force[2]
    thrust = float(np.linalg.norm(force))
    roll = math.asin(max(-1.0, min(1.0, -fy / thrust)))
    pitch = math.atan2(fx, fz)
    roll = max(-gains.tilt_max, min(gains.tilt_max, roll))
    pitch = max(-gains.tilt_max, min(gains.tilt_max, pitch))
    # thrust for the vertical part once tilted: T cθ cφ = f_z
    thrust = fz / (math.cos(roll) * math.cos(pitch))
    return roll, pitch, float(min(gains.thrust_max, max(gains.thrust_min, thrust)))
