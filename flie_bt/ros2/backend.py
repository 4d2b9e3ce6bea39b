"""The ``type: ros2`` backend: sensors in, setpoints out, for a flight controller behind MAVROS.

Pose from ``pose_topic`` (mocap or VIO), camera from the RealSense topics, and one
geometry_msgs/PoseStamped per control period on ``setpoint_topic`` (``/mavros/setpoint_position/local``,
ENU in ``world_frame``: MAVROS turns it into SET_POSITION_TARGET_LOCAL_NED). Arming and the OFFBOARD
switch stay with the pilot (or a MAVROS service call outside flie-bt): ``mavros_msgs`` has no wheel on
PyPI, so its services cannot be called here. ``arm()`` starts the setpoint stream at the vehicle's
pose, which is what PX4 needs before the pilot may switch to OFFBOARD.

The flight state is read from the pose: TAKING_OFF until within ``takeoff_tolerance`` of the take-off
altitude, LANDING until within ``landed_tolerance`` of ``ground_z``; a pose older than ``pose_timeout``
in the air is FAILED ("pose lost"). Time is the wall clock (``advance`` sleeps).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from flie_bt.platform import BackendError, FlightState, Reference, SensorFrame, VehicleState
from flie_bt.ros2 import convert
from flie_bt.ros2.camera import Ros2Camera
from flie_bt.ros2.node import RELIABLE, Ros2Node
from flie_bt.ros2.params import Ros2BackendParams, Ros2Params
from flie_bt.ros2.pose import Ros2Pose


class Ros2Backend:
    """A Backend over ROS 2 topics only."""

    def __init__(
        self,
        ros2: Ros2Params = Ros2Params(),  # noqa: B008
        params: Ros2BackendParams = Ros2BackendParams(),  # noqa: B008
        clock: Callable[[], float] = _time.monotonic,
    ) -> None:
        self.ros2, self.params, self._clock = ros2, params, clock
        self._t0 = clock()
        self.node = Ros2Node("flie_bt", ros2.domain_id)
        self.pose = Ros2Pose(self.node.node, ros2)
        self.camera = (
            Ros2Camera(self.node.node, ros2, pose=self.state, clock=self.time, poses=self.pose)
            if params.camera
            else None
        )
        self.setpoints = self.node.node.create_publisher(PoseStamped, ros2.setpoint_topic, RELIABLE)
        self.sent = 0
        self.failure: str | None = None
        self._flight = FlightState.DISARMED
        self._target: Reference | None = None
        self._next = self.time()
        deadline = clock() + params.connect_timeout
        while self.pose.latest() is None:
            if clock() > deadline:
                self.close()
                raise BackendError(f"no pose on {ros2.pose_topic} within {params.connect_timeout:g} s")
            _time.sleep(0.02)

    # ------------------------------------------------------------------ Backend
    def time(self) -> float:
        """Wall seconds since the backend started."""
        return self._clock() - self._t0

    def state(self) -> VehicleState:
        """The latest pose, with the flight state this backend tracks."""
        pose = self.pose.latest()
        assert pose is not None
        return VehicleState(pose.position, pose.yaw, self.time(), pose.velocity, pose.roll, pose.pitch,
                            self._flight)  # fmt: skip

    def arm(self) -> None:
        """Start streaming a hold at the current pose (the pilot arms and switches to OFFBOARD)."""
        if self._flight is FlightState.DISARMED:
            s = self.state()
            self._target = Reference(s.position.copy(), s.yaw)
            self._flight = FlightState.LANDED

    def takeoff(self, altitude: float) -> None:
        """Set point ``altitude`` m above ground_z, over where the vehicle stands."""
        if self._flight is not FlightState.LANDED:
            raise BackendError(f"takeoff() in {self._flight.value}: arm first")
        s = self.state()
        self._target = Reference(
            np.array([s.position[0], s.position[1], self.params.ground_z + altitude]), s.yaw
        )
        self._flight = FlightState.TAKING_OFF

    def set_reference(self, reference: Reference) -> None:
        """Fly to ``reference`` (streamed every control period)."""
        if self._flight in (FlightState.FLYING, FlightState.TAKING_OFF):
            self._target = Reference(np.asarray(reference.position, dtype=float).copy(), float(reference.yaw))

    def land(self) -> None:
        """Descend onto ground_z where the vehicle is."""
        if self._flight in (FlightState.FLYING, FlightState.TAKING_OFF):
            s = self.state()
            self._target = Reference(np.array([s.position[0], s.position[1], self.params.ground_z]), s.yaw)
            self._flight = FlightState.LANDING

    def frame(self) -> SensorFrame | None:
        """The latest paired camera frame (None without the camera or before the first)."""
        return self.camera.frame(self.time()) if self.camera is not None else None

    def advance(self, duration: float) -> None:
        """Sleep ``duration`` s, publishing a setpoint each control period and following the pose."""
        if duration < 0 or not math.isfinite(duration):
            raise BackendError(f"advance() needs a finite duration >= 0, got {duration}")
        end = self.time() + duration
        period = 1.0 / self.params.control_rate
        while True:
            now = self.time()
            if now >= self._next:
                self._step(now)
                self._next = max(self._next + period, now)
            if now >= end:
                return
            _time.sleep(max(0.0, min(self._next, end) - now))

    def close(self) -> None:
        """Stop publishing and shut the node down; safe to call twice."""
        self.node.close()

    # ------------------------------------------------------------------ internals
    def _step(self, now: float) -> None:
        pose = self.pose.latest()
        flying = self._flight in (FlightState.TAKING_OFF, FlightState.FLYING, FlightState.LANDING)
        if pose is not None and flying and self.pose.age() > self.params.pose_timeout:
            self._flight, self.failure = FlightState.FAILED, f"pose lost: none on {self.ros2.pose_topic}"
            return
        if self._target is None or self._flight is FlightState.FAILED or pose is None:
            return
        z, p = pose.position[2], self.params
        if self._flight is FlightState.TAKING_OFF and abs(z - self._target.position[2]) < p.takeoff_tolerance:
            self._flight = FlightState.FLYING
        elif self._flight is FlightState.LANDING and z - p.ground_z < p.landed_tolerance:
            self._flight = FlightState.LANDED
        t = self._target
        self.setpoints.publish(convert.pose_stamped(t.position, t.yaw, now, self.ros2.world_frame))
        self.sent += 1


def backend_factory(config: Any) -> Ros2Backend:
    """The ``type: ros2`` factory (``flie-bt run``): the section checked key by key like the others."""
    from flie_bt.config.backends import RUN_LOOP_KEYS
    from flie_bt.config.errors import MissionErrors
    from flie_bt.config.fields import build, value_mark

    raw = config.raw.get("backend") if hasattr(config, "raw") else None
    section = raw if isinstance(raw, Mapping) else getattr(config, "options", config)
    errors: list = []
    mark = getattr(section, "mark", None)
    ignore = (*RUN_LOOP_KEYS, "name", "ros2")
    params = build(Ros2BackendParams, section, "backend", mark, errors, ignore=ignore)
    ros2 = build(Ros2Params, section.get("ros2"), "backend.ros2", value_mark(section, "ros2", mark), errors)
    if errors:
        raise MissionErrors(errors)
    return Ros2Backend(ros2, params)
