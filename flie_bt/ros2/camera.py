"""A camera source on ROS 2 topics: depth + colour + CameraInfo, depth and colour paired by stamp.

Subscribes with the sensor-data QoS the RealSense driver publishes with. A depth image and a colour
image are one frame when their header stamps are within ``pair_tolerance`` (the driver stamps aligned
depth with its colour frame's time, so they match exactly there); the newest complete pair wins. The
intrinsics are the latest CameraInfo's K (the colour stream's: aligned depth shares it). A frame is
placed with the vehicle pose at the moment the pair completed, through the mission's mounting, as the
RealSense source does; its stamp is that backend time. With a ROS 2 pose source (mocap, VIO) the frame
is placed with the pose at the *image's* stamp instead (what a TF lookup at the header time gives).
"""

from __future__ import annotations

import collections
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from sensor_msgs.msg import CameraInfo, Image

from flie_bt.perception.camera import optical_pose, rotation_rpy
from flie_bt.platform import SensorFrame, VehicleState
from flie_bt.ros2 import convert
from flie_bt.ros2.node import RELIABLE, SENSOR
from flie_bt.ros2.params import Ros2Params


class Ros2Camera:
    """A CameraSource (``frame``, ``waiting_since``, ``close``) fed by a node's subscriptions."""

    def __init__(
        self,
        node: Any,
        params: Ros2Params,
        *,
        pose: Callable[[], VehicleState] | None = None,
        clock: Callable[[], float] | None = None,
        poses: Any = None,
        owner: Any = None,
    ) -> None:
        self.params = params
        self._poses = poses  # a Ros2Pose: frames placed with the pose at their stamp
        self._owner = owner  # a Ros2Node this source closes
        self._pose = pose
        self._clock = clock or (lambda: 0.0)
        self._lock = threading.Lock()
        self._depth: collections.deque[tuple[float, Image]] = collections.deque(maxlen=8)
        self._color: collections.deque[tuple[float, Image]] = collections.deque(maxlen=8)
        self._info: CameraInfo | None = None
        self._pair: tuple[Image, Image | None, float] | None = None  # depth, colour, backend time
        self._since = self._clock()
        self.frames = 0
        self.errors: list[str] = []
        qos = RELIABLE if params.camera_qos == "reliable" else SENSOR
        self._subs = [
            node.create_subscription(Image, params.depth_topic, lambda m: self._add(self._depth, m), qos),
            node.create_subscription(CameraInfo, params.camera_info_topic, self._on_info, qos),
        ]
        if params.color_topic:
            self._subs.append(
                node.create_subscription(Image, params.color_topic, lambda m: self._add(self._color, m), qos)
            )

    def _on_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._info = msg

    def _add(self, queue: collections.deque[tuple[float, Image]], msg: Image) -> None:
        with self._lock:
            queue.append((convert.stamp_seconds(msg.header.stamp), msg))
            self._match()

    def _match(self) -> None:
        """The newest depth with a colour image within the tolerance (or alone without a colour topic)."""
        for t_depth, depth in reversed(self._depth):
            if not self.params.color_topic:
                self._complete(depth, None)
                return
            best = min(self._color, key=lambda tc: abs(tc[0] - t_depth), default=None)
            if best is not None and abs(best[0] - t_depth) <= self.params.pair_tolerance:
                self._complete(depth, best[1])
                return

    def _complete(self, depth: Image, color: Image | None) -> None:
        if self._pair is not None and self._pair[0] is depth:
            return
        self._pair = (depth, color, self._clock())
        self._since = self._pair[2]

    def frame(self, now: float) -> SensorFrame | None:
        """The newest paired frame, converted and placed (None before the first pair and CameraInfo)."""
        with self._lock:
            pair, info = self._pair, self._info
        if pair is None or info is None:
            return None
        depth_msg, color_msg, arrived = pair
        try:
            depth = convert.depth_from_image(depth_msg)
            rgb = convert.rgb_from_image(color_msg) if color_msg is not None else None
            intrinsics = convert.intrinsics_from_info(info)
        except ValueError as exc:
            if str(exc) not in self.errors:
                self.errors.append(str(exc))
            return None
        if depth.shape != (intrinsics.height, intrinsics.width) or (
            rgb is not None and rgb.shape[:2] != depth.shape
        ):
            msg = (
                f"depth {depth.shape}, colour {None if rgb is None else rgb.shape[:2]} and CameraInfo differ"
            )
            if msg not in self.errors:
                self.errors.append(msg)
            return None
        self.frames += 1
        stamp = convert.stamp_seconds(depth_msg.header.stamp)
        return SensorFrame(depth, rgb, intrinsics, self._optical_pose(stamp), arrived)

    def _optical_pose(self, stamp: float) -> np.ndarray:
        s = self._poses.at(stamp, self.params.pair_tolerance) if self._poses is not None else None
        if s is None and self._pose is None:
            return np.eye(4)
        if s is None:
            s = self._pose()
        mount = np.asarray(self.params.mount_translation, dtype=float)
        return optical_pose(
            s.position, rotation_rpy(s.roll, s.pitch, s.yaw), mount, math.radians(self.params.mount_pitch_deg)
        )

    def waiting_since(self) -> float | None:
        """Backend time of the last complete pair (a stream is always wanted)."""
        with self._lock:
            return self._since

    def close(self) -> None:
        """Close the owning node, if this source owns one (safe to call twice)."""
        if self._owner is not None:
            self._owner.close()
            self._owner = None
