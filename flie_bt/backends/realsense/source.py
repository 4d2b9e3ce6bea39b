"""Depth + colour from a RealSense (or a recording, or a software device), depth aligned to colour.

* :func:`align_frameset` is the whole conversion: ``rs.align(rs.stream.color)`` on one frameset, the
  aligned Z16 depth times the depth scale (metres, 0 = no return), the colour image as RGB, and the
  pinhole intrinsics of the colour stream (which the aligned depth now shares). Lens distortion is
  ignored: the D455's colour stream reports Brown-Conrady coefficients near zero and the perception
  pipeline is pinhole.
* :class:`RealSenseCamera` is the backend's camera source: it owns an ``rs.pipeline`` (a device by
  serial, the first one, or a recording via ``enable_device_from_file``) or any ``poll()`` callable
  returning framesets (a ``software_device`` syncer in tests); it keeps the newest frameset on every
  poll and aligns only when a frame is asked for. Frames are stamped with the backend time they arrived
  and placed with the vehicle pose at that moment through the mission's mounting (``mount_translation``
  in the body FLU frame, ``mount_pitch_deg`` downward tilt).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from flie_bt.perception.camera import CameraIntrinsics, optical_pose, rotation_rpy
from flie_bt.platform import SensorFrame, VehicleState


class RealSenseUnavailableError(RuntimeError):
    """pyrealsense2 cannot be loaded here: no RealSense can be opened (a RuntimeError, like "no device")."""


@dataclass(frozen=True)
class RealSenseParams:
    """Streams, device and mounting of the camera (the ``backend.realsense`` section of a mission)."""

    width: int = 848
    height: int = 480
    fps: int = 30
    serial: str = ""  # a device serial number ("" = the first camera found)
    playback: str = ""  # a recording to play instead of a device (.db3 from SDK 2.56 on, .bag before)
    repeat_playback: bool = False
    realtime_playback: bool = True  # False: deliver recorded frames as fast as they are read
    mount_translation: tuple[float, float, float] = (0.12, 0.0, 0.0)  # m, optical centre in body FLU
    mount_pitch_deg: float = 0.0  # downward tilt of the optical axis


@dataclass(frozen=True)
class AlignedFrame:
    """Depth aligned to colour, in the colour camera's pinhole model."""

    depth: np.ndarray  # float32 metres, 0 = invalid
    rgb: np.ndarray | None  # uint8 H x W x 3
    intrinsics: CameraIntrinsics
    depth_scale: float  # metres per Z16 unit, as the device reported it
    timestamp_ms: float  # the device's timestamp


def intrinsics_from_rs(intr: Any) -> CameraIntrinsics:
    """Our pinhole intrinsics from an ``rs.intrinsics`` (pixel centres at integer coordinates in both)."""
    return CameraIntrinsics(
        int(intr.width), int(intr.height), float(intr.fx), float(intr.fy), float(intr.ppx), float(intr.ppy)
    )


def align_frameset(frameset: Any, align: Any, depth_scale: float | None = None) -> AlignedFrame | None:
    """Align one frameset's depth to its colour; None when either stream is missing.

    ``depth_scale`` (metres per unit) defaults to the depth frame's own units (the sensor's
    ``depth_units`` option, as the device, the recording or the software device reports it).
    """
    if frameset is None or frameset.size() < 2:
        return None
    aligned = align.process(frameset)
    depth_frame = aligned.get_depth_frame()
    color_frame = aligned.get_color_frame()
    if not depth_frame or not color_frame:
        return None
    if depth_scale is None:
        depth_scale = float(depth_frame.as_depth_frame().get_units())
    z16 = np.asanyarray(depth_frame.get_data())
    depth = z16.astype(np.float32) * np.float32(depth_scale)
    rgb = np.asanyarray(color_frame.get_data()).copy()
    fmt = str(color_frame.profile.format()).rsplit(".", 1)[-1]
    if fmt == "bgr8":
        rgb = rgb[:, :, ::-1].copy()
    elif fmt not in ("rgb8",):
        raise ValueError(f"colour format {fmt} not supported (use rgb8 or bgr8)")
    intr = color_frame.profile.as_video_stream_profile().get_intrinsics()
    return AlignedFrame(
        depth, rgb, intrinsics_from_rs(intr), float(depth_scale), float(frameset.get_timestamp())
    )


class RealSenseCamera:
    """A CameraSource on a RealSense pipeline (or on any frameset poller)."""

    def __init__(
        self,
        params: RealSenseParams = RealSenseParams(),
        *,
        pose: Callable[[], VehicleState] | None = None,
        clock: Callable[[], float] | None = None,
        poll: Callable[[], Any] | None = None,
        depth_scale: float | None = None,
    ) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as exc:  # not installed, or its system library (libusb-1.0) is missing
            raise RealSenseUnavailableError(
                f"pyrealsense2 cannot be imported ({exc}): install the `vehicle` extra; on Debian/Ubuntu "
                "it needs `apt-get install libusb-1.0-0`"
            ) from exc

        self.params = params
        self._rs = rs
        self._pose = pose
        self._clock = clock or (lambda: 0.0)
        self._align = rs.align(rs.stream.color)
        self.pipeline = None
        self.depth_scale = depth_scale  # None: each depth frame's own units
        if poll is None:
            self.pipeline = rs.pipeline()
            config = rs.config()
            if params.playback:
                config.enable_device_from_file(params.playback, repeat_playback=params.repeat_playback)
            else:
                if params.serial:
                    config.enable_device(params.serial)
                config.enable_stream(rs.stream.depth, params.width, params.height, rs.format.z16, params.fps)
                config.enable_stream(rs.stream.color, params.width, params.height, rs.format.rgb8, params.fps)
            profile = self.pipeline.start(config)
            device = profile.get_device()
            if params.playback:
                device.as_playback().set_real_time(params.realtime_playback)
            if self.depth_scale is None:
                self.depth_scale = float(device.first_depth_sensor().get_depth_scale())
            poll = self._poll_pipeline
        self._poll = poll
        self._latest: Any = None
        self._latest_time: float | None = None
        self._since = self._clock()
        self.frames = 0

    def _poll_pipeline(self) -> Any:
        frames = self.pipeline.poll_for_frames()
        return frames if frames else None

    def update(self) -> None:
        """Take the newest frameset that has arrived (keeps it; older ones are dropped)."""
        for _ in range(64):  # bounded: a poller hands out at most its queue
            frames = self._poll()
            if frames is None or not frames:  # None, or an empty frame (nothing new)
                return
            if frames.size() >= 2:
                frames.keep()
                self._latest = frames
                self._latest_time = self._clock()
                self._since = self._latest_time

    def frame(self, now: float) -> SensorFrame | None:
        """The newest frame, aligned, placed with the vehicle's pose (None before the first)."""
        self.update()
        if self._latest is None:
            return None
        aligned = align_frameset(self._latest, self._align, self.depth_scale)
        if aligned is None:
            return None
        self.frames += 1
        stamp = self._latest_time if self._latest_time is not None else now
        return SensorFrame(aligned.depth, aligned.rgb, aligned.intrinsics, self._optical_pose(), stamp)

    def _optical_pose(self) -> np.ndarray:
        if self._pose is None:
            return np.eye(4)
        s = self._pose()
        mount = np.asarray(self.params.mount_translation, dtype=float)
        return optical_pose(
            s.position, rotation_rpy(s.roll, s.pitch, s.yaw), mount, math.radians(self.params.mount_pitch_deg)
        )

    def waiting_since(self) -> float | None:
        """Backend time of the last frame (a stream is always wanted)."""
        self.update()
        return self._since

    def close(self) -> None:
        """Stop the pipeline; safe to call twice."""
        if self.pipeline is not None:
            with contextlib.suppress(RuntimeError):  # not started, or already stopped
                self.pipeline.stop()
            self.pipeline = None
