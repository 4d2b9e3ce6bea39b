"""A pose source on ROS 2: geometry_msgs/PoseStamped (motion capture, e.g. vrpn_mocap) or
nav_msgs/Odometry (VIO), REP 103/105: the pose is world (ENU) from body (FLU).

A message whose ``header.frame_id`` is neither empty nor the configured ``world_frame`` is dropped and
counted (a mocap in another frame would place the vehicle wrongly); an Odometry's twist is in its
``child_frame_id`` (body) frame, as REP 105 says, and is rotated to world here.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from flie_bt.perception.camera import rotation_rpy
from flie_bt.platform import FlightState, VehicleState
from flie_bt.ros2 import convert
from flie_bt.ros2.node import SENSOR
from flie_bt.ros2.params import Ros2Params


class Ros2Pose:
    """The latest pose on ``params.pose_topic``; ``latest()`` is a VehicleState (or None before one)."""

    def __init__(self, node: Any, params: Ros2Params) -> None:
        self.params = params
        self._lock = threading.Lock()
        self._state: VehicleState | None = None
        self._history: collections.deque[VehicleState] = collections.deque(maxlen=256)
        self.owner: Any = None  # a Ros2Node this source closes
        self._arrival: float | None = None  # time.monotonic() of the latest pose
        self.received = 0
        self.wrong_frame = 0
        kind = Odometry if params.pose_type == "odometry" else PoseStamped
        self._sub = node.create_subscription(kind, params.pose_topic, self._on_msg, SENSOR)

    def _on_msg(self, msg: Any) -> None:
        if msg.header.frame_id not in ("", self.params.world_frame):
            with self._lock:
                self.wrong_frame += 1
            return
        pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
        try:
            roll, pitch, yaw = convert.rpy_from_quaternion(pose.orientation)
        except ValueError:
            return
        position = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
        velocity = np.zeros(3)
        if isinstance(msg, Odometry):
            v = msg.twist.twist.linear
            velocity = rotation_rpy(roll, pitch, yaw) @ np.array([v.x, v.y, v.z], dtype=float)
        state = VehicleState(position, yaw, convert.stamp_seconds(msg.header.stamp), velocity, roll, pitch,
                             FlightState.FLYING)  # fmt: skip
        with self._lock:
            self._state = state
            self._history.append(state)
            self._arrival = time.monotonic()
            self.received += 1

    def latest(self) -> VehicleState | None:
        """The newest pose (stamped with its header time), None before the first."""
        with self._lock:
            return self._state

    def age(self) -> float:
        """Wall seconds since the latest pose arrived (inf before the first)."""
        with self._lock:
            return math.inf if self._arrival is None else time.monotonic() - self._arrival

    def at(self, stamp: float, tolerance: float) -> VehicleState | None:
        """The pose whose stamp is nearest ``stamp`` (a TF lookup at an image's time), None beyond
        ``tolerance`` s."""
        with self._lock:
            best = min(self._history, key=lambda s: abs(s.stamp - stamp), default=None)
        return best if best is not None and abs(best.stamp - stamp) <= tolerance else None

    def close(self) -> None:
        """Close the owning node, if this source owns one."""
        if self.owner is not None:
            self.owner.close()
            self.owner = None
