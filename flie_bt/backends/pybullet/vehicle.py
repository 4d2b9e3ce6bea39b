"""A rigid-body quadrotor in PyBullet: four motors with lag, per-motor thrust and yaw-torque coefficients,
and linear drag. It only turns motor-speed commands into forces; the flight controller decides them.

Two ways to move the body, the same forces either way: :meth:`Quadrotor.apply` hands them to PyBullet
for its next ``stepSimulation`` (and :meth:`Quadrotor.read` reads the result back), or
:meth:`Quadrotor.integrate` advances :attr:`Quadrotor.rigid` (:mod:`.rigid_body`) in plain Python.
:meth:`Quadrotor.push` and :meth:`Quadrotor.pull` copy the state between the two.

Body frame FLU (x forward, y left, z up), motors in the PX4 "quad X" order: 0 front-right, 1 rear-left,
2 front-left, 3 rear-right; motors 0 and 1 spin counter-clockwise (seen from above), so their reaction
torque on the body is clockwise (−z), motors 2 and 3 the opposite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from flie_bt.backends.pybullet.rigid_body import RigidBody, RigidState

__all__ = ["MOTOR_LAYOUT", "MOTOR_YAW_SIGN", "Quadrotor", "RigidState", "VehicleParams"]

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


class Quadrotor:
    """The MAV body in a PyBullet client: motor dynamics in, external forces and torques out."""

    def __init__(
        self,
        client: int,
        params: VehicleParams = VehicleParams(),
        position: np.ndarray | None = None,
        yaw: float = 0.0,
        gravity: float = 9.81,
    ) -> None:
        """``gravity`` (m/s², down) is for :meth:`integrate`; PyBullet's own is the client's."""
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
        self._speeds = [0.0, 0.0, 0.0, 0.0]  # rad/s, plain floats (see motor_speeds)
        # rows: collective thrust, roll torque, pitch torque, yaw torque per squared motor speed
        self._wrench = np.vstack(
            [self._kf, self._pos[:, 1] * self._kf, -self._pos[:, 0] * self._kf, self._km]
        )
        self._wrench_rows = tuple(tuple(float(v) for v in row) for row in self._wrench)
        self._drag_tuple = tuple(float(v) for v in self._drag)
        self._max_speed = float(params.max_motor_speed)
        self._body_buffer = np.zeros((3, 2))
        self._alpha_dt, self._alpha = -1.0, 0.0
        self.rigid = RigidBody(params.mass, params.inertia, gravity)
        self.rigid.set(start, p.getQuaternionFromEuler([0.0, 0.0, yaw]))

    @property
    def motor_speeds(self) -> np.ndarray:
        """The four motor speeds (rad/s), a copy."""
        return np.array(self._speeds)

    @motor_speeds.setter
    def motor_speeds(self, speeds: np.ndarray) -> None:
        self._speeds = [float(v) for v in np.asarray(speeds, dtype=float).reshape(4)]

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
        return self._kf * np.square(self._speeds)

    def apply(self, motor_speed_commands: np.ndarray, dt: float, state: RigidState | None = None) -> None:
        """Advance the motor lag by ``dt`` and apply this step's thrust, yaw torque and drag.

        Call once before each ``stepSimulation`` (PyBullet clears external forces after a step).
        """
        self._lag(dt)
        cmd = np.minimum(np.maximum(motor_speed_commands, 0.0), self.params.max_motor_speed)
        w = np.array(self._speeds)
        w += self._alpha * (cmd - w)
        self._speeds = w.tolist()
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

    def integrate(
        self,
        motor_speed_commands: tuple[float, float, float, float],
        dt: float,
        wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Advance the motor lag and :attr:`rigid` by ``dt`` under thrust, yaw torque, drag, gravity and
        a world-frame ``wind`` force (N): what :meth:`apply` and one ``stepSimulation`` do in free space."""
        if dt != self._alpha_dt:
            self._lag(dt)
        a, top = self._alpha, self._max_speed
        c0, c1, c2, c3 = motor_speed_commands
        w0, w1, w2, w3 = self._speeds
        w0 += a * (min(max(c0, 0.0), top) - w0)
        w1 += a * (min(max(c1, 0.0), top) - w1)
        w2 += a * (min(max(c2, 0.0), top) - w2)
        w3 += a * (min(max(c3, 0.0), top) - w3)
        self._speeds = [w0, w1, w2, w3]
        w0, w1, w2, w3 = w0 * w0, w1 * w1, w2 * w2, w3 * w3
        rf, rx, ry, rz = self._wrench_rows
        force = (0.0, 0.0, rf[0] * w0 + rf[1] * w1 + rf[2] * w2 + rf[3] * w3)
        torque = (
            rx[0] * w0 + rx[1] * w1 + rx[2] * w2 + rx[3] * w3,
            ry[0] * w0 + ry[1] * w1 + ry[2] * w2 + ry[3] * w3,
            rz[0] * w0 + rz[1] * w1 + rz[2] * w2 + rz[3] * w3,
        )
        self.rigid.step(force, torque, wind, self._drag_tuple, dt)

    def push(self) -> None:
        """Copy :attr:`rigid`'s state into PyBullet (before PyBullet steps, renders or queries it)."""
        rb = self.rigid
        omega = np.array(rb.rotation()).reshape(3, 3) @ rb.rates  # PyBullet's angular velocity: world
        p.resetBasePositionAndOrientation(self.body, rb.position, rb.quaternion, physicsClientId=self.client)
        p.resetBaseVelocity(self.body, rb.velocity, omega.tolist(), physicsClientId=self.client)

    def pull(self, state: RigidState | None = None) -> None:
        """Copy PyBullet's state (``state``, read now if None) into :attr:`rigid`."""
        s = self.read() if state is None else state
        self.rigid.set(s.position, s.quaternion, s.velocity, s.body_rates)

    def _lag(self, dt: float) -> None:
        """The motor lag's per-step factor for ``dt`` (kept until dt changes)."""
        if dt != self._alpha_dt:
            self._alpha_dt, self._alpha = dt, 1.0 - math.exp(-dt / self.params.motor_time_constant)

    def stop_motors(self) -> None:
        """Cut the motors at once (disarm, crash)."""
        self._speeds = [0.0, 0.0, 0.0, 0.0]

    def reset(self, position: np.ndarray, yaw: float) -> None:
        """Put the body at rest at a pose (in PyBullet and in :attr:`rigid`)."""
        position = np.asarray(position, dtype=float).tolist()
        quaternion = p.getQuaternionFromEuler([0, 0, yaw])
        p.resetBasePositionAndOrientation(self.body, position, quaternion, physicsClientId=self.client)
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        self.rigid.set(position, quaternion)
        self.stop_motors()
