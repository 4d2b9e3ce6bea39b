"""The vehicle's one rigid body integrated in plain Python: 6-DoF Newton-Euler at the physics rate.

PyBullet's ``stepSimulation`` costs tens of microseconds a step through its Python API, most of it
call overhead and the broadphase of a world where nothing moves but the vehicle. In free flight the
vehicle is one rigid body under its own wrench, drag, gravity and wind, which a few dozen float
operations integrate as PyBullet does: semi-implicit (symplectic) Euler — velocities from this step's
forces, then positions from the new velocities, the orientation by the exponential map of the new body
rates. The backend hands the body back to PyBullet whenever it is near a surface (see
:mod:`.clearance`), where contacts need the engine's solver.

Scalars on purpose (not numpy): 3-vectors cost more to allocate than to compute with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RigidState:
    """True state of the body (world frame unless noted)."""

    position: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3) world-from-body
    velocity: np.ndarray  # (3,)
    body_rates: np.ndarray  # (3,) rad/s, body frame
    quaternion: tuple[float, float, float, float]

    @property
    def rpy(self) -> tuple[float, float, float]:
        """ZYX Euler angles (roll, pitch, yaw) of ``rotation``."""
        r = self.rotation
        pitch = -math.asin(max(-1.0, min(1.0, r[2, 0])))
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
        return roll, pitch, yaw


class RigidBody:
    """Pose, velocity and body rates of one rigid body with a diagonal inertia (FLU body frame).

    The quaternion is PyBullet's (x, y, z, w), world-from-body, renormalised every step.
    """

    def __init__(self, mass: float, inertia: tuple[float, float, float], gravity: float = 9.81) -> None:
        self.mass = float(mass)
        self.inertia = tuple(float(j) for j in inertia)
        self.gravity = float(gravity)
        self.position = [0.0, 0.0, 0.0]
        self.quaternion = [0.0, 0.0, 0.0, 1.0]
        self.velocity = [0.0, 0.0, 0.0]  # world frame
        self.rates = [0.0, 0.0, 0.0]  # body frame

    def set(
        self,
        position: tuple[float, float, float],
        quaternion: tuple[float, float, float, float],
        velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
        rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Put the body in a state (world position and velocity, body rates)."""
        self.position = [float(v) for v in position]
        x, y, z, w = (float(v) for v in quaternion)
        n = math.sqrt(x * x + y * y + z * z + w * w)
        self.quaternion = [x / n, y / n, z / n, w / n]
        self.velocity = [float(v) for v in velocity]
        self.rates = [float(v) for v in rates]

    def rotation(self) -> tuple[float, ...]:
        """World-from-body rotation, row-major (r00, r01, r02, r10, ..., r22)."""
        x, y, z, w = self.quaternion
        return (
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )

    def roll_pitch(self) -> tuple[float, float]:
        """ZYX roll and pitch (what the attitude loop needs every step, without the full matrix)."""
        x, y, z, w = self.quaternion
        r20 = 2.0 * (x * z - w * y)
        r21 = 2.0 * (y * z + w * x)
        r22 = 1.0 - 2.0 * (x * x + y * y)
        return math.atan2(r21, r22), -math.asin(max(-1.0, min(1.0, r20)))

    def step(
        self,
        force_body: tuple[float, float, float],
        torque_body: tuple[float, float, float],
        force_world: tuple[float, float, float],
        drag: tuple[float, float, float],
        dt: float,
    ) -> None:
        """Advance by ``dt`` under a body-frame force and torque, a world-frame force, gravity and a
        linear drag ``drag`` (N per m/s, body axes) on this step's velocity."""
        x, y, z, w = self.quaternion  # rotation(), inlined
        r00, r01, r02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)
        r10, r11, r12 = 2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)
        r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
        vx, vy, vz = self.velocity
        fx = force_body[0] - drag[0] * (r00 * vx + r10 * vy + r20 * vz)
        fy = force_body[1] - drag[1] * (r01 * vx + r11 * vy + r21 * vz)
        fz = force_body[2] - drag[2] * (r02 * vx + r12 * vy + r22 * vz)
        m = self.mass
        vx += dt * ((r00 * fx + r01 * fy + r02 * fz + force_world[0]) / m)
        vy += dt * ((r10 * fx + r11 * fy + r12 * fz + force_world[1]) / m)
        vz += dt * ((r20 * fx + r21 * fy + r22 * fz + force_world[2]) / m - self.gravity)
        self.velocity = [vx, vy, vz]
        jx, jy, jz = self.inertia
        p_, q_, r_ = self.rates
        tx, ty, tz = torque_body
        # Euler's equations: J ω̇ = τ − ω × J ω
        p_, q_, r_ = (
            p_ + dt * (tx - q_ * r_ * (jz - jy)) / jx,
            q_ + dt * (ty - r_ * p_ * (jx - jz)) / jy,
            r_ + dt * (tz - p_ * q_ * (jy - jx)) / jz,
        )
        self.rates = [p_, q_, r_]
        px, py, pz = self.position
        self.position = [px + dt * vx, py + dt * vy, pz + dt * vz]
        # q <- q * exp(omega dt / 2), omega in the body frame
        angle = math.sqrt(p_ * p_ + q_ * q_ + r_ * r_) * dt
        if angle > 0.0:
            s = math.sin(0.5 * angle) * dt / angle
            dx, dy, dz, dw = p_ * s, q_ * s, r_ * s, math.cos(0.5 * angle)
            x, y, z, w = (
                w * dx + x * dw + y * dz - z * dy,
                w * dy - x * dz + y * dw + z * dx,
                w * dz + x * dy - y * dx + z * dw,
                w * dw - x * dx - y * dy - z * dz,
            )
            n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
            self.quaternion = [x * n, y * n, z * n, w * n]

    def state(self) -> RigidState:
        """The state as the rest of the backend reads it (numpy arrays, built once per call)."""
        rot = np.array(self.rotation()).reshape(3, 3)
        pos, vel, rates = np.array(self.position), np.array(self.velocity), np.array(self.rates)
        return RigidState(pos, rot, vel, rates, tuple(self.quaternion))
