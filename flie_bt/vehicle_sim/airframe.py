"""The simulated vehicle behind the loopback flight controller: the PyBullet backend, driven from outside.

:class:`Airframe` is :class:`~flie_bt.backends.pybullet.PybulletBackend` with the flight controller's
modes on top, through the backend's public methods only: an external attitude command (what
SET_ATTITUDE_TARGET asks for), flown as the backend's ``attitude_source`` for as long as it is set, and
otherwise the backend's own position loop — the emulated flight controller's "position mode"
(SET_POSITION_TARGET_LOCAL_NED, hold, land).
"""

from __future__ import annotations

import math
from typing import Any

from flie_bt.backends.pybullet import PybulletBackend, World
from flie_bt.platform import FlightState, Reference, VehicleState


class Airframe(PybulletBackend):
    """PyBullet vehicle with an optional external attitude command (roll, pitch, yaw, thrust m/s²)."""

    attitude_yaw_gain: float = 2.8  # 1/s: yaw set point -> yaw rate (PX4 MC_YAW_P default)
    attitude_yaw_max_rate: float = 1.5  # rad/s (the emulated rate loop's yaw limit)

    def __init__(self, world: World, **backend: Any) -> None:
        """``backend``: PybulletBackend's keyword arguments (its ``attitude_source`` is this airframe's)."""
        self.attitude_command: tuple[float, float, float, float] | None = None
        super().__init__(world, attitude_source=self._attitude, **backend)

    def fly_to(self, reference: Reference) -> None:
        """Track ``reference`` with the airframe's position loop; take off first when on the ground."""
        self.attitude_command = None
        state = self.flight_state
        if state is FlightState.LANDED and reference.position[2] - self.ground_z < 0.15:
            return  # a set point on the ground: stay there
        if state in (FlightState.LANDED, FlightState.TAKING_OFF):
            self.takeoff_to(reference)
        elif state in (FlightState.FLYING, FlightState.LANDING):
            self.set_reference(reference)

    def hold(self) -> None:
        """Hold the current estimated position and yaw (position loop)."""
        self.attitude_command = None
        if self.flight_state in (FlightState.FLYING, FlightState.TAKING_OFF):
            est = self.state()
            self.set_reference(Reference(est.position, est.yaw))

    def command_attitude(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """Fly an attitude + thrust (m/s²) command; on the ground, spin up when it would lift off."""
        if self.flight_state is FlightState.LANDED and thrust > 0.5 * 9.81:
            self.takeoff(1.0)  # enters TAKING_OFF (motors on); the attitude command flies it
        self.attitude_command = (float(roll), float(pitch), float(yaw), float(thrust))

    def disarm(self) -> None:
        """Motors off (on the ground, or forced)."""
        self.attitude_command = None
        super().disarm()

    def _attitude(self, est: VehicleState) -> tuple[float, float, float, float] | None:
        """The attitude command as u = [φ, θ, ψ̇, T]: a P loop turns its yaw set point into a rate."""
        if self.attitude_command is None:
            return None
        roll, pitch, yaw_sp, thrust = self.attitude_command
        error = math.remainder(yaw_sp - est.yaw, 2.0 * math.pi)
        limit = self.attitude_yaw_max_rate
        return roll, pitch, max(-limit, min(limit, self.attitude_yaw_gain * error)), thrust
