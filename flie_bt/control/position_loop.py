"""The position loop every NMPC-flown vehicle runs at its control rate (the PyBullet backend, the MAVLink
backend's attitude mode and, through the first, the loopback flight controller).

One step: a reference governor moves the set point towards the target at ``max_speed`` (a far
reference is not one big NMPC step); the yaw loop gives ψ̇; the NMPC gives [φ, θ, T] for the set point
(or, when told to fail, its own fallback: the previous plan, then the PD hold of
:mod:`flie_bt.control.hold`); a hover-thrust estimator (as PX4's) adds a bounded offset to T, since the
NMPC has no integral action and a hover thrust that differs from the model's g (motor spread, lag, the
mixer's nominal coefficients, a real vehicle's mass) leaves a steady altitude offset. The altitude
error (set point − estimate) is integrated only while the set point holds the target's altitude: a
climb's tracking lag would wind it up. ``failing_since`` is the time of the first failed solve of the
current run of failures (the safety layer's controller watchdog reads it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flie_bt.control.nmpc import Nmpc, NmpcResult, YawController


@dataclass(frozen=True)
class PositionLoopParams:
    """Control rate, the governor's speed and the hover-thrust estimator's gain and bound."""

    rate: float  # Hz, control steps per second (the NMPC's dt is 1 / rate)
    max_speed: float = 0.6  # m/s: the set point moves towards the target at most this fast
    hover_gain: float = 1.5  # m/s² of T per m·s of altitude error (0: no estimator)
    hover_bias_max: float = 2.0  # m/s², the bound on the estimator's offset


@dataclass(frozen=True)
class LoopCommand:
    """The paper's u = [φ, θ, ψ̇, T] for the flight controller, and the solve it came from."""

    roll: float  # rad
    pitch: float  # rad
    yaw_rate: float  # rad/s
    thrust: float  # m/s², mass-normalised: the NMPC's T plus the hover bias
    result: NmpcResult


def move_towards(point: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """``point`` moved at most ``max_step`` metres straight towards ``target`` (a new array)."""
    step = target - point
    dist = float(np.linalg.norm(step))
    return target.copy() if dist <= max_step else point + step * (max_step / dist)


class PositionLoop:
    """Governor + NMPC + yaw loop + hover-thrust estimator, with their state (one per vehicle)."""

    def __init__(self, nmpc: Nmpc, yaw_loop: YawController, params: PositionLoopParams) -> None:
        self.nmpc = nmpc
        self.yaw_loop = yaw_loop
        self.params = params
        self.setpoint = np.zeros(3)  # the governor's set point, moving towards the target
        self.hover_bias = 0.0  # m/s², the hover-thrust estimator's offset on T
        self.failing_since: float | None = None  # first failed solve of the current run

    def restart(self, position: np.ndarray) -> None:
        """A new flight from ``position`` (take-off from the ground): no warm start, no bias."""
        self.nmpc.reset()
        self.hover_bias = 0.0
        self.idle(position)

    def idle(self, position: np.ndarray) -> None:
        """No controller runs (on the ground, motors idle): the set point stays with the vehicle."""
        self.setpoint = np.array(position, dtype=float).reshape(3)
        self.failing_since = None

    def step(
        self,
        state: np.ndarray,
        yaw: float,
        target: np.ndarray,
        target_yaw: float,
        now: float,
        *,
        speed: float | None = None,
        estimate_hover: bool = True,
        fail: str | None = None,
    ) -> LoopCommand:
        """One control step from ``state`` = [p, v, φ, θ] (world ENU) and heading ``yaw`` towards
        ``target`` / ``target_yaw``. ``speed`` overrides ``max_speed`` (a landing's descent);
        ``estimate_hover`` False (a take-off, a landing) leaves the bias as it is; ``fail`` skips the
        solve and flies the NMPC's fallback with that status (an injected controller fault)."""
        prm = self.params
        target = np.asarray(target, dtype=float).reshape(3)
        max_speed = prm.max_speed if speed is None else speed
        self.setpoint = move_towards(self.setpoint, target, max_speed / prm.rate)
        yaw_rate = self.yaw_loop.rate(yaw, target_yaw)
        if fail is not None:
            result = self.nmpc.fallback(fail, state, self.setpoint, yaw)
        else:
            result = self.nmpc.solve(state, self.setpoint, None, yaw=yaw, yaw_rate=yaw_rate)
        if result.ok:
            self.failing_since = None
        elif self.failing_since is None:
            self.failing_since = now
        settled = abs(float(target[2] - self.setpoint[2])) < 1e-9  # not in a climb or descent
        if estimate_hover and settled and prm.hover_gain > 0:
            bound, error, dt = prm.hover_bias_max, float(self.setpoint[2] - state[2]), 1.0 / prm.rate
            self.hover_bias = min(bound, max(-bound, self.hover_bias + prm.hover_gain * error * dt))
        return LoopCommand(
            result.roll_cmd, result.pitch_cmd, yaw_rate, result.thrust + self.hover_bias, result
        )
