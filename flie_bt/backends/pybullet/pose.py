"""The pose source: what the vehicle believes its pose is (a motion-capture system, with errors).

The paper's claim is that a map-free planner survives positioning drift, so the simulation can add
white measurement noise and a slow drift (a constant bias rate plus a random walk) to the true pose. Both
are off by default. The controller and the behaviours see only this estimate; the backend keeps the
truth separately for the metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseNoiseParams:
    """Errors of the emulated motion-capture pose (all zero: a perfect pose, the default)."""

    position_noise: float = 0.0  # m, σ of white noise per axis, per sample
    yaw_noise: float = 0.0  # rad, σ of white noise per sample
    drift_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, constant growth of the bias
    drift_yaw_rate: float = 0.0  # rad/s, constant growth of the yaw bias
    random_walk: float = 0.0  # m/√s, position bias random walk per axis
    yaw_random_walk: float = 0.0  # rad/√s

    @property
    def enabled(self) -> bool:
        """True when any error is switched on."""
        return any(
            (
                self.position_noise,
                self.yaw_noise,
                any(self.drift_velocity),
                self.drift_yaw_rate,
                self.random_walk,
                self.yaw_random_walk,
            )
        )


class PoseSource:
    """Turns the true pose into the estimate: ``estimate = truth + bias(t) + noise`` (seeded)."""

    def __init__(self, params: PoseNoiseParams = PoseNoiseParams(), seed: int = 0) -> None:
        self.params = params
        self._rng = np.random.default_rng(seed)
        self.bias = np.zeros(3)
        self.yaw_bias = 0.0

    def advance(self, dt: float) -> None:
        """Let the drift grow over ``dt`` seconds."""
        prm = self.params
        self.bias = self.bias + np.asarray(prm.drift_velocity, dtype=float) * dt
        self.yaw_bias += prm.drift_yaw_rate * dt
        if prm.random_walk > 0:
            self.bias = self.bias + self._rng.normal(0.0, prm.random_walk * math.sqrt(dt), 3)
        if prm.yaw_random_walk > 0:
            self.yaw_bias += float(self._rng.normal(0.0, prm.yaw_random_walk * math.sqrt(dt)))

    def estimate(
        self, position: np.ndarray, yaw: float, velocity: np.ndarray
    ) -> tuple[np.ndarray, float, np.ndarray]:
        """(position, yaw, velocity) as measured. The velocity carries the drift rate, not the noise
        (a mocap velocity is filtered)."""
        prm = self.params
        pos = np.asarray(position, dtype=float) + self.bias
        yaw_est = yaw + self.yaw_bias
        if prm.position_noise > 0:
            pos = pos + self._rng.normal(0.0, prm.position_noise, 3)
        if prm.yaw_noise > 0:
            yaw_est += float(self._rng.normal(0.0, prm.yaw_noise))
        vel = np.asarray(velocity, dtype=float) + np.asarray(prm.drift_velocity, dtype=float)
        return pos, math.remainder(yaw_est, 2.0 * math.pi), vel
