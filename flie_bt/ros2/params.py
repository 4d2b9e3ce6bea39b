"""The ``backend.ros2`` section: topic names, frames, QoS and mounting, validated like every other key.

Camera QoS: realsense2_camera publishes images reliable (its ``*_qos`` parameters default to
SYSTEM_DEFAULT); a best-effort subscription (``sensor_data``, the default) matches that and any
best-effort driver, ``reliable`` asks for every frame (large images over a congested link then queue).

Defaults are the drivers' own topics: realsense2_camera (4.x, ``ros2 launch realsense2_camera
rs_launch.py align_depth.enable:=true``: namespace ``camera``, node ``camera``), vrpn_mocap
(``/vrpn_mocap/<tracker>/pose``) and MAVROS (``/mavros/setpoint_position/local``). Sensor streams use
the sensor-data QoS (best effort, keep last 5) as those drivers publish them; mission-out topics are
reliable and transient-local for the slow ones (tree, clouds, path), so RViz2 or Foxglove started late
still gets the latest.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_TOPIC = re.compile(r"^~?/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_FRAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_/]*$")
POSE_TYPES = ("pose", "odometry")
CAMERA_QOS = ("sensor_data", "reliable")
DEPTH_ENCODINGS = ("16UC1", "32FC1")  # 16UC1 millimetres (RealSense), 32FC1 metres


@dataclass(frozen=True)
class Ros2Params:
    """Topics, frames and mounting (every key of ``backend.ros2``)."""

    depth_topic: str = "/camera/camera/aligned_depth_to_color/image_raw"
    color_topic: str = "/camera/camera/color/image_raw"
    camera_info_topic: str = "/camera/camera/color/camera_info"
    pair_tolerance: float = 0.02  # s: a depth and a colour image are one frame when stamps are this close
    camera_qos: str = "sensor_data"  # sensor_data: best effort (matches any publisher) | reliable
    pose_topic: str = "/vrpn_mocap/flie/pose"
    pose_type: str = "pose"  # pose: geometry_msgs/PoseStamped (mocap) | odometry: nav_msgs/Odometry (VIO)
    world_frame: str = "map"  # REP 105, ENU
    body_frame: str = "base_link"  # REP 103, FLU
    setpoint_topic: str = "/mavros/setpoint_position/local"
    publish: bool = False  # mission out
    namespace: str = "/flie"  # mission-out topics live under it
    mount_translation: tuple[float, float, float] = (0.12, 0.0, 0.0)  # m, optical centre in body FLU
    mount_pitch_deg: float = 0.0  # downward tilt of the optical axis
    domain_id: int = -1  # ROS_DOMAIN_ID (-1: the environment's)

    def __post_init__(self) -> None:
        for name in ("depth_topic", "color_topic", "camera_info_topic", "pose_topic", "setpoint_topic",
                     "namespace"):  # fmt: skip
            value = getattr(self, name)
            if not _TOPIC.match(value):
                raise ValueError(f"{name} '{value}' is not a ROS 2 topic name (letters, digits, _ and /)")
        for name in ("world_frame", "body_frame"):
            if not _FRAME.match(getattr(self, name)):
                raise ValueError(f"{name} '{getattr(self, name)}' is not a frame id")
        if self.pose_type not in POSE_TYPES:
            raise ValueError(f"pose_type '{self.pose_type}' is not one of {', '.join(POSE_TYPES)}")
        if self.camera_qos not in CAMERA_QOS:
            raise ValueError(f"camera_qos '{self.camera_qos}' is not one of {', '.join(CAMERA_QOS)}")
        if not self.pair_tolerance > 0:
            raise ValueError(f"pair_tolerance must be > 0, got {self.pair_tolerance}")
        if not -1 <= self.domain_id <= 232:
            raise ValueError(f"domain_id must be in [-1, 232], got {self.domain_id}")

    def topic(self, name: str) -> str:
        """A mission-out topic under :attr:`namespace`."""
        return f"{self.namespace.rstrip('/')}/{name}"


@dataclass(frozen=True)
class Ros2BackendParams:
    """The ``backend:`` keys of ``type: ros2`` besides the ``ros2`` section."""

    control_rate: float = 20.0  # Hz: setpoints per second (PX4 wants > 2 Hz)
    ground_z: float = 0.0  # m, world ENU: take-off altitudes are above it, landing ends on it
    takeoff_tolerance: float = 0.1  # m
    landed_tolerance: float = 0.08  # m above ground_z: LANDING -> LANDED
    pose_timeout: float = 0.5  # s without a pose in the air: FAILED
    connect_timeout: float = 10.0  # s to wait for the first pose
    camera: bool = True  # subscribe to the camera topics

    def __post_init__(self) -> None:
        if not self.control_rate > 2.0:
            raise ValueError(f"control_rate must be > 2 Hz (PX4's offboard minimum), got {self.control_rate}")
