"""The simulated vehicle on ROS 2: a PyBullet frame and pose published as the real drivers would.

Depth on ``depth_topic`` (16UC1 millimetres, as realsense2_camera's aligned depth, or 32FC1 metres),
colour (rgb8) and CameraInfo with the same stamp and frame (``camera_color_optical_frame``), the pose
as PoseStamped (vrpn_mocap style) or Odometry (VIO style) in ``world_frame``. Used by the loopback
test and the two-terminal recipe (docs/vehicle.md) to stand in for the camera and the mocap.

In lock-step the simulated clock must not outrun delivery (a real camera's frames arrive in real
time; a lock-stepped simulation can run many times faster than its frames cross DDS), so
:meth:`VehiclePublisher.publish_frame` can wait until every reliable reader has acknowledged the frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from sensor_msgs.msg import CameraInfo, Image

from flie_bt.platform import SensorFrame, VehicleState
from flie_bt.ros2 import convert
from flie_bt.ros2.node import RELIABLE, SENSOR
from flie_bt.ros2.params import Ros2Params

OPTICAL_FRAME = "camera_color_optical_frame"  # realsense2_camera's colour optical frame id


class VehiclePublisher:
    """Publishes frames and poses on a node with the drivers' topics and QoS."""

    def __init__(self, node: Any, params: Ros2Params, depth_encoding: str = "16UC1") -> None:
        self.params = params
        self.depth_encoding = depth_encoding
        # images and CameraInfo reliable, as realsense2_camera's SYSTEM_DEFAULT; the pose best effort
        self.depth = node.create_publisher(Image, params.depth_topic, RELIABLE)
        self.color = (
            node.create_publisher(Image, params.color_topic, RELIABLE) if params.color_topic else None
        )
        self.info = node.create_publisher(CameraInfo, params.camera_info_topic, RELIABLE)
        kind = Odometry if params.pose_type == "odometry" else PoseStamped
        self.pose = node.create_publisher(kind, params.pose_topic, SENSOR)

    def publish_frame(self, frame: SensorFrame, seconds: float, wait: float = 0.0) -> bool:
        """Depth, colour and CameraInfo, one stamp; with ``wait`` > 0, wait up to that many wall seconds
        for the reliable readers' acknowledgements (True when all acknowledged, or not waiting)."""
        self.info.publish(convert.camera_info(frame.intrinsics, seconds, OPTICAL_FRAME))
        if self.color is not None and frame.rgb is not None:
            self.color.publish(convert.rgb_image(frame.rgb, seconds, OPTICAL_FRAME))
        self.depth.publish(convert.depth_image(frame.depth, self.depth_encoding, seconds, OPTICAL_FRAME))
        if wait <= 0:
            return True
        timeout = Duration(nanoseconds=int(wait * 1e9))
        pubs = [self.info, self.depth] + ([self.color] if self.color is not None else [])
        return all(p.wait_for_all_acked(timeout) for p in pubs)

    def on_setpoint(self, node: Any, params: Ros2Params, callback: Any) -> None:
        """Call ``callback(position ENU, yaw)`` for every PoseStamped on ``setpoint_topic`` (MAVROS's
        setpoint_position/local subscription, reliable)."""

        def handle(msg: PoseStamped) -> None:
            p = msg.pose.position
            try:
                _, _, yaw = convert.rpy_from_quaternion(msg.pose.orientation)
            except ValueError:
                return
            callback(np.array([p.x, p.y, p.z], dtype=float), yaw)

        self._setpoint_sub = node.create_subscription(PoseStamped, params.setpoint_topic, handle, RELIABLE)

    def publish_pose(self, state: VehicleState, seconds: float) -> None:
        """The vehicle pose (world ENU from body FLU)."""
        p = self.params
        stamped = convert.pose_stamped(
            state.position, state.yaw, seconds, p.world_frame, state.roll, state.pitch
        )
        if p.pose_type == "odometry":
            msg = Odometry(header=stamped.header, child_frame_id=p.body_frame)
            msg.pose.pose = stamped.pose
            body_velocity = convert_body_velocity(state)
            msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = body_velocity
            self.pose.publish(msg)
        else:
            self.pose.publish(stamped)


def convert_body_velocity(state: VehicleState) -> tuple[float, float, float]:
    """World velocity in the body (FLU) frame, as an Odometry twist carries it (REP 105)."""
    from flie_bt.perception.camera import rotation_rpy

    v = rotation_rpy(state.roll, state.pitch, state.yaw).T @ state.velocity
    return float(v[0]), float(v[1]), float(v[2])
