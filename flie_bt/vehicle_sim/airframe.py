"""The simulated vehicle behind the loopback flight controller: the PyBullet backend, driven from outside.

:class:`Airframe` is :class:`~flie_bt.backends.pybullet.PybulletBackend` with one addition: an external
attitude command (what SET_ATTITUDE_TARGET asks for) that replaces the backend's own position loop
(reference governor + NMPC) for as long as it is set. Without it, the airframe flies its own position
loop — the emulated flight controller's "position mode" (SET_POSITION_TARGET_LOCAL_NED, hold, land).
It relies on PybulletBackend's internals (``_control_step``, ``_estimate``, ``_flight_state``): it lives
next to the simulator, not in the public API.
"""

from __future__ import annotations

import math

import numpy as np

from flie_bt.backends.base import FlightState, Reference, VehicleState
from flie_bt.backends.pybullet import PybulletBackend

CLIMB_OUT = 0.3  # m above the ground: an attitude-mode take-off is airborne (ground contact is a crash)


class Airframe(PybulletBackend):
    """PyBullet vehicle with an optional external attitude command (roll, pitch, yaw, thrust m/s²)."""

    attitude_command: tuple[float, float, float, float] | None = None
    attitude_yaw_gain: float = 2.8  # 1/s: yaw set point -> yaw rate (PX4 MC_YAW_P default)
    attitude_yaw_max_rate: float = 1.5  # rad/s (the emulated rate loop's yaw limit)

    @property
    def ground_z(self) -> float:
        """Ground height at the start (the take-off reference)."""
        return self._ground_z

    @property
    def body_rates(self) -> np.ndarray:
        """True body rates (FLU, rad/s), what the flight controller's gyro measures."""
        return self._truth.body_rates.copy()

    def measure(self) -> VehicleState:
        """The estimate of the vehicle's state *now* (PybulletBackend.state() is the one measured at the
        last control step, up to a period old): what the flight controller's estimator streams."""
        return self._measure()

    def fly_to(self, reference: Reference) -> None:
        """Track ``reference`` with the airframe's position loop; take off first when on the ground."""
        self.attitude_command = None
        state = self._flight_state
        if state is FlightState.LANDED:
            if reference.position[2] - self._ground_z < 0.15:
                return  # a set point on the ground: stay there
            self.takeoff(float(reference.position[2] - self._ground_z))
            state = self._flight_state
        if state is FlightState.TAKING_OFF:
            self._target = Reference(np.asarray(reference.position, dtype=float).copy(), reference.yaw)
        elif state in (FlightState.FLYING, FlightState.LANDING):
            self.set_reference(reference)

    def hold(self) -> None:
        """Hold the current estimated position and yaw (position loop)."""
        self.attitude_command = None
        if self._flight_state in (FlightState.FLYING, FlightState.TAKING_OFF):
            est = self._estimate
            self.set_reference(Reference(est.position.copy(), est.yaw))

    def command_attitude(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """Fly an attitude + thrust (m/s²) command; on the ground, spin up when it would lift off."""
        if self._flight_state is FlightState.LANDED and thrust > 0.5 * 9.81:
            self.takeoff(1.0)  # enters TAKING_OFF (motors on); the attitude command flies it
        self.attitude_command = (float(roll), float(pitch), float(yaw), float(thrust))

    def disarm(self) -> None:
        """Motors off (on the ground, or forced)."""
        self.attitude_command = None
        self._target = None
        if self._flight_state is not FlightState.FAILED:
            self._flight_state = FlightState.DISARMED
        self.fc.command(0.0, 0.0, 0.0, 0.0)

    def _control_step(self) -> None:
        cmd = self.attitude_command
        if cmd is None or self._flight_state not in (FlightState.TAKING_OFF, FlightState.FLYING):
            super()._control_step()
            return
        self.pose_source.advance(1.0 / self.sim.control_rate)
        self._estimate = est = self._measure()
        roll, pitch, yaw_sp, thrust = cmd
        error = math.remainder(yaw_sp - est.yaw, 2.0 * math.pi)
        limit = self.attitude_yaw_max_rate
        rate = max(-limit, min(limit, self.attitude_yaw_gain * error))
        self._command = (roll, pitch, rate, thrust)
        self.fc.command(*self._command)
        if self._flight_state is FlightState.TAKING_OFF and est.position[2] - self._ground_z > CLIMB_OUT:
            self._flight_state = FlightState.FLYING
