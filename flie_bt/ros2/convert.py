"""ROS 2 messages ↔ the project's arrays. Pure (message classes from the ros2 extra, no DDS).

Images: depth ``16UC1`` is millimetres (the RealSense driver's, 0 = no return) and ``32FC1`` metres
(NaN/0 = invalid); colour ``rgb8`` or ``bgr8``; ``step`` and ``is_bigendian`` honoured. CameraInfo gives
the pinhole K (distortion ignored, as the RealSense path does). Poses are REP 103/105: world ENU, body
FLU, a quaternion (x, y, z, w) world-from-body.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from flie_bt.perception.camera import CameraIntrinsics, quaternion_rpy


def stamp_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time → seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def to_stamp(seconds: float) -> Time:
    """Seconds → builtin_interfaces/Time."""
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=min(999_999_999, round((seconds - sec) * 1e9)))


def header(seconds: float, frame_id: str) -> Header:
    """A std_msgs/Header."""
    return Header(stamp=to_stamp(seconds), frame_id=frame_id)


def _plane(msg: Image, dtype: np.dtype, channels: int) -> np.ndarray:
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
    width_bytes = msg.width * channels * dt.itemsize
    pixels = np.ascontiguousarray(row[:, :width_bytes]).view(dt)
    shape = (msg.height, msg.width) if channels == 1 else (msg.height, msg.width, channels)
    return pixels.reshape(shape).astype(dt.newbyteorder("="))


def depth_from_image(msg: Image) -> np.ndarray:
    """float32 metres (0 = invalid) from a 16UC1 (mm) or 32FC1 (m) image."""
    if msg.encoding in ("16UC1", "mono16"):
        return _plane(msg, np.uint16, 1).astype(np.float32) * np.float32(1e-3)
    if msg.encoding == "32FC1":
        depth = _plane(msg, np.float32, 1)
        return np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    raise ValueError(f"depth encoding '{msg.encoding}' not supported (16UC1 millimetres or 32FC1 metres)")


def rgb_from_image(msg: Image) -> np.ndarray:
    """uint8 H x W x 3 RGB from an rgb8 or bgr8 image."""
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"colour encoding '{msg.encoding}' not supported (rgb8 or bgr8)")
    rgb = _plane(msg, np.uint8, 3)
    return rgb[:, :, ::-1].copy() if msg.encoding == "bgr8" else rgb


def depth_image(depth: np.ndarray, encoding: str, seconds: float, frame_id: str) -> Image:
    """An Image from float32 metres: 16UC1 (mm, rounded, saturating at 65.535 m) or 32FC1."""
    h, w = depth.shape
    if encoding == "16UC1":
        data = np.clip(np.round(np.nan_to_num(depth) * 1000.0), 0, 65535).astype("<u2")
    elif encoding == "32FC1":
        data = np.asarray(depth, dtype="<f4")
    else:
        raise ValueError(f"depth encoding '{encoding}' not supported")
    step = w * data.itemsize
    return Image(header=header(seconds, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0,
                 step=step, data=data.tobytes())  # fmt: skip


def rgb_image(rgb: np.ndarray, seconds: float, frame_id: str) -> Image:
    """An rgb8 Image."""
    h, w, _ = rgb.shape
    return Image(header=header(seconds, frame_id), height=h, width=w, encoding="rgb8", is_bigendian=0,
                 step=3 * w, data=np.ascontiguousarray(rgb, dtype=np.uint8).tobytes())  # fmt: skip


def intrinsics_from_info(msg: CameraInfo) -> CameraIntrinsics:
    """Pinhole intrinsics from CameraInfo.k (row-major 3 x 3)."""
    k = list(msg.k)
    if k[0] <= 0 or k[4] <= 0:
        raise ValueError("CameraInfo without a calibration (k[0], k[4] must be > 0)")
    return CameraIntrinsics(
        int(msg.width), int(msg.height), float(k[0]), float(k[4]), float(k[2]), float(k[5])
    )


def camera_info(k: CameraIntrinsics, seconds: float, frame_id: str) -> CameraInfo:
    """CameraInfo of pinhole intrinsics (no distortion)."""
    kk = [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]
    p = [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return CameraInfo(header=header(seconds, frame_id), width=k.width, height=k.height,
                      distortion_model="plumb_bob", d=[0.0] * 5, k=kk, r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                      p=p)  # fmt: skip


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> Quaternion:
    """geometry_msgs/Quaternion of ZYX Euler angles, world-from-body (perception.camera.quaternion_rpy)."""
    x, y, z, w = quaternion_rpy(roll, pitch, yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def rpy_from_quaternion(q: Quaternion) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion; raises on a zero or non-finite one."""
    x, y, z, w = q.x, q.y, q.z, q.w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-6:
        raise ValueError("pose orientation is not a quaternion")
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def pose_msg(position: Sequence[float], roll: float, pitch: float, yaw: float) -> Pose:
    """geometry_msgs/Pose."""
    x, y, z = (float(v) for v in position)
    return Pose(position=Point(x=x, y=y, z=z), orientation=quaternion_from_rpy(roll, pitch, yaw))


def pose_stamped(position: Sequence[float], yaw: float, seconds: float, frame_id: str,
                 roll: float = 0.0, pitch: float = 0.0) -> PoseStamped:  # fmt: skip
    """geometry_msgs/PoseStamped."""
    return PoseStamped(header=header(seconds, frame_id), pose=pose_msg(position, roll, pitch, yaw))


def cloud2(points: np.ndarray, seconds: float, frame_id: str) -> PointCloud2:
    """sensor_msgs/PointCloud2 of N x 3 points (float32 x, y, z; dense)."""
    pts = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3))
    fields = [
        PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyz")
    ]
    return PointCloud2(header=header(seconds, frame_id), height=1, width=len(pts), fields=fields,
                       is_bigendian=False, point_step=12, row_step=12 * len(pts), data=pts.tobytes(),
                       is_dense=True)  # fmt: skip


def points_from_cloud2(msg: PointCloud2) -> np.ndarray:
    """N x 3 float points of a PointCloud2 with float32 x, y, z fields."""
    offsets = {f.name: f.offset for f in msg.fields if f.datatype == PointField.FLOAT32}
    if not {"x", "y", "z"} <= offsets.keys():
        raise ValueError("PointCloud2 without float32 x, y, z fields")
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    cols = [raw[:, offsets[c] : offsets[c] + 4].copy().view("<f4")[:, 0] for c in "xyz"]
    return np.stack(cols, axis=1).astype(float)


def path(poses: Sequence[tuple[Sequence[float], float]], seconds: float, frame_id: str) -> Path:
    """nav_msgs/Path of (position, yaw) pairs."""
    return Path(header=header(seconds, frame_id),
                poses=[pose_stamped(p, yaw, seconds, frame_id) for p, yaw in poses])  # fmt: skip


def marker(kind: int, ident: int, ns: str, position: Sequence[float], yaw: float, seconds: float,
           frame_id: str, scale: float, rgba: tuple[float, float, float, float]) -> Marker:  # fmt: skip
    """A visualization_msgs/Marker (ADD) at a pose."""
    m = Marker(header=header(seconds, frame_id), ns=ns, id=ident, type=kind, action=Marker.ADD)
    m.pose = pose_msg(position, 0.0, 0.0, yaw)
    m.scale.x = scale * (3.0 if kind == Marker.ARROW else 1.0)
    m.scale.y = m.scale.z = scale
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m
