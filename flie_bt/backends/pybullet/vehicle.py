"""A rigid-body quadrotor in PyBullet: four motors with lag, per-motor thrust and yaw-torque coefficients,
and linear drag. It only turns motor-speed commands into forces; the flight controller decides them.

Body frame FLU (x forward, y left, z up), motors in the PX4 "quad X" order: 0 front-right, 1 rear-left,
2 front-left, 3 rear-right; motors 0 and 1 spin counter-clockwise (seen from above), so their reaction
torque on the body is clockwise (−z), motors 2 and 3 the opposite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

#: x, y of each motor in units of arm_length / sqrt(2) (PX4 quad X order).
MOTOR_LAYOUT = np.array([[1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [-1.0, -1.0]])
#: Sign of each motor's reaction torque about +z.
MOTOR_YAW_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the simulated MAV (a ~1.5 kg, 0.45 m-class quadrotor like the paper's)."""

    mass: float = 1.5  # kg
    inertia: tuple[float, float, float] = (0.02, 0.02, 0.035)  # kg m², principal, body frame
    arm_length: float = 0.225  # m, centre to motor
    thrust_coefficients: tuple[float, float, float, float] = (8.5e-6, 8.5e-6, 8.5e-6, 8.5e-6)  # N/(rad/s)²
    yaw_torque_coefficients: tuple[float, float, float, float] = (
        1.4e-7,
        1.4e-7,
        1.4e-7,
        1.4e-7,
    )  # N m/(rad/s)²
    motor_time_constant: float = 0.02  # s, first-order lag of each motor's speed
    max_motor_speed: float = 1000.0  # rad/s
    drag: tuple[float, float, float] = (0.1, 0.1, 0.2)  # 1/s: mass-normalised linear drag, body axes
    body_size: tuple[float, float, float] = (0.45, 0.45, 0.12)  # m, the collision box (props included)

    @property
    def motor_positions(self) -> np.ndarray:
        """(4, 2) motor x, y in the body frame (m)."""
        return MOTOR_LAYOUT * self.arm_length / math.sqrt(2.0)


@dataclass(frozen=True)
class RigidState:
    """True state of the body, read back from PyBullet (world frame unless noted)."""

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


class Quadrotor:
    """The MAV body in a PyBullet client: motor dynamics in, external forces and torques out."""

    def __init__(
        self,
        client: int,
        params: VehicleParams = VehicleParams(),
        position: np.ndarray | None = None,
        yaw: float = 0.0,
    ) -> None:
        self.client = client
        self.params = params
        half = [s / 2.0 for s in params.body_size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=[0.1, 0.1, 0.1, 1], physicsClientId=client
        )
        start = np.zeros(3) if position is None else np.asarray(position, dtype=float)
        self.body = p.createMultiBody(
            params.mass,
            col,
            vis,
            start.tolist(),
            p.getQuaternionFromEuler([0.0, 0.0, yaw]),
            physicsClientId=client,
        )
        p.changeDynamics(
            self.body,
            -1,
            linearDamping=0.0,
            angularDamping=0.0,
            localInertiaDiagonal=list(params.inertia),
            physicsClientId=client,
        )
        self._kf = np.asarray(params.thrust_coefficients, dtype=float)
        self._km = np.asarray(params.yaw_torque_coefficients, dtype=float) * MOTOR_YAW_SIGN
        self._pos = params.motor_positions
        self._drag = np.asarray(params.drag, dtype=float) * params.mass
        self.motor_speeds = np.zeros(4)
        # rows: collective thrust, roll torque, pitch torque, yaw torque per squared motor speed
        self._wrench = np.vstack(
            [self._kf, self._pos[:, 1] * self._kf, -self._pos[:, 0] * self._kf, self._km]
        )
        self._body_buffer = np.zeros((3, 2))
        self._alpha_dt, self._alpha = -1.0, 0.0

    @property
    def half_height(self) -> float:
        """Distance from the body centre to its bottom (m): where it rests on the ground."""
        return self.params.body_size[2] / 2.0

    def read(self) -> RigidState:
        """The true state from the physics engine."""
        pos, quat = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        vel, omega = p.getBaseVelocity(self.body, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(quat, physicsClientId=self.client)).reshape(3, 3)
        return RigidState(np.array(pos), rot, np.array(vel), rot.T @ np.array(omega), quat)

    def motor_forces(self) -> np.ndarray:
        """Thrust of each motor (N) at the current motor speeds."""
        return self._kf * self.motor_speeds**2

    def apply(self, motor_speed_commands: np.ndarray, dt: float, state: RigidState | None = None) -> None:
        """Advance the motor lag by ``dt`` and apply this step's thrust, yaw torque and drag.

        Call once before each ``stepSimulation`` (PyBullet clears external forces after a step).
        """
        if dt != self._alpha_dt:
            self._alpha_dt, self._alpha = dt, 1.0 - math.exp(-dt / self.params.motor_time_constant)
        cmd = np.minimum(np.maximum(motor_speed_commands, 0.0), self.params.max_motor_speed)
        w = self.motor_speeds
        w += self._alpha * (cmd - w)
        wrench = self._wrench @ (w * w)  # [F, τx, τy, τz] in the body frame
        s = self.read() if state is None else state
        rot = s.rotation
        body = self._body_buffer
        body[:, 0] = -self._drag * (s.velocity @ rot)  # drag in body axes
        body[2, 0] += wrench[0]
        body[:, 1] = wrench[1:]
        world = rot @ body  # columns: force, torque
        p.applyExternalForce(
            self.body,
            -1,
            world[:, 0].tolist(),
            s.position.tolist(),
            p.WORLD_FRAME,
            physicsClientId=self.client,
        )
        p.applyExternalTorque(self.body, -1, world[:, 1].tolist(), p.WORLD_FRAME, physicsClientId=self.client)

    def stop_motors(self) -> None:
        """Cut the motors at once (disarm, crash)."""
        self.motor_speeds[:] = 0.0

    def reset(self, position: np.ndarray, yaw: float) -> None:
        """Put the body at rest at a pose."""
        p.resetBasePositionAndOrientation(
            self.body,
            np.asarray(position, dtype=float).tolist(),
            p.getQuaternionFromEuler([0, 0, yaw]),
            physicsClientId=self.client,
        )
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        self.stop_motors()
