"""The RealSense source without a camera: pyrealsense2's software_device with known intrinsics, and a
recording of it played back with enable_device_from_file; clouds checked against rs2_deproject."""

import numpy as np
import pytest

#: Why these tests skip, and how to enable them (tests/test_realsense_skip.py checks the skip itself).
REASON = (
    "pyrealsense2 cannot be imported: on x86_64 the `vehicle` extra installs it, and on Debian/Ubuntu it "
    "needs the system library libusb-1.0 (`apt-get install libusb-1.0-0` enables these tests)"
)
rs = pytest.importorskip("pyrealsense2", exc_type=ImportError, reason=REASON)

from flie_bt.backends.realsense import RealSenseCamera, RealSenseParams, align_frameset  # noqa: E402
from flie_bt.perception.camera import optical_pose, rotation_rpy  # noqa: E402
from flie_bt.perception.cloud import depth_to_points  # noqa: E402
from flie_bt.platform import VehicleState  # noqa: E402

W, H = 848, 480
UNITS = 0.0001  # 0.1 mm per unit: not the default 1 mm, so that reading it from the device matters
COLOR = (W, H, 424.0, 426.0, 421.3, 238.7)  # colour intrinsics (the frame's, after alignment)
DEPTH = (W, H, 380.0, 382.0, 425.1, 241.2)  # depth intrinsics: a wider field of view


def _intr(w, h, fx, fy, cx, cy):
    i = rs.intrinsics()
    i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = w, h, fx, fy, cx, cy
    i.model = rs.distortion.none
    i.coeffs = [0.0] * 5
    return i


def plane_depth(index=0):
    """A plane tilted about the vertical axis, z = 1.2 m + 0.4 x, in the depth camera (Z16 units)."""
    _, _, fx, _, cx, _ = DEPTH
    u = np.arange(W)[None, :].repeat(H, 0)
    a = (u - cx) / fx  # x = a z on the pixel's ray
    z = 1.2 / (1.0 - 0.4 * a)
    return np.round(z / UNITS).astype(np.uint16) + np.uint16(index)


def color_image(index=0):
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = (np.arange(W) % 256)[None, :]
    rgb[..., 1] = (np.arange(H) % 256)[:, None]
    rgb[..., 2] = index
    return rgb


class SoftwareCamera:
    """A software_device with a depth and a colour sensor, as a D455 would present them."""

    def __init__(self, record_to=None):
        self.device = rs.software_device()
        self.depth_sensor = self.device.add_sensor("Depth")
        self.color_sensor = self.device.add_sensor("Color")
        self.depth_sensor.add_read_only_option(rs.option.depth_units, UNITS)
        self.depth_profile = self._stream(self.depth_sensor, rs.stream.depth, rs.format.z16, 2, 1, DEPTH)
        self.color_profile = self._stream(self.color_sensor, rs.stream.color, rs.format.rgb8, 3, 2, COLOR)
        extrinsics = rs.extrinsics()
        extrinsics.rotation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
        extrinsics.translation = [0.0, 0.0, 0.0]
        self.depth_profile.register_extrinsics_to(self.color_profile, extrinsics)
        self.recorder = rs.recorder(str(record_to), self.device) if record_to else None
        self.depth_sensor.open(self.depth_profile)
        self.color_sensor.open(self.color_profile)
        self.syncer = rs.syncer()
        self.depth_sensor.start(self.syncer)
        self.color_sensor.start(self.syncer)
        self._alive = []  # pixel buffers must outlive on_video_frame

    @staticmethod
    def _stream(sensor, kind, fmt, bpp, uid, intr):
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = kind, 0, uid
        vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = W, H, 30, bpp, fmt
        vs.intrinsics = _intr(*intr)
        return sensor.add_video_stream(vs)

    def push(self, index):
        for sensor, profile, pixels, bpp in (
            (self.depth_sensor, self.depth_profile, plane_depth(index), 2),
            (self.color_sensor, self.color_profile, color_image(index), 3),
        ):
            self._alive.append(pixels)
            frame = rs.software_video_frame()
            frame.pixels, frame.bpp, frame.stride = pixels, bpp, W * bpp
            frame.timestamp, frame.frame_number = index * 1000.0 / 30.0, index
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.profile = profile.as_video_stream_profile()
            sensor.on_video_frame(frame)

    def close(self):
        for sensor in (self.depth_sensor, self.color_sensor):
            sensor.stop()
            sensor.close()
        self.recorder = None


def push_until_pair(cam, first=0, tries=6):
    """Push frame pairs until the syncer hands out a depth + colour frameset (the first one it matches
    may come only with the next push)."""
    for i in range(first, first + tries):
        cam.push(i)
        ok, frames = cam.syncer.try_wait_for_frames(500)
        if ok and frames.size() == 2:
            return frames
    raise AssertionError("no depth + colour frameset")


def check_cloud(depth, intrinsics):
    """Our deprojection equals librealsense's, and the aligned cloud lies on the plane."""
    points = depth_to_points(depth, intrinsics)
    assert len(points) > 0.8 * W * H
    color = _intr(*COLOR)
    rows, cols = np.nonzero(depth > 0)
    pick = np.random.default_rng(0).choice(len(rows), 200, replace=False)
    ours = np.column_stack(
        [
            (cols - intrinsics.cx) / intrinsics.fx * depth[rows, cols],
            (rows - intrinsics.cy) / intrinsics.fy * depth[rows, cols],
            depth[rows, cols],
        ]
    )
    for i in pick:
        theirs = rs.rs2_deproject_pixel_to_point(
            color, [float(cols[i]), float(rows[i])], float(depth[rows[i], cols[i]])
        )
        assert np.allclose(ours[i], theirs, atol=1e-6)
    # the same plane: z = 1.2 + 0.4 x, within a few depth quanta and the alignment's pixel footprint
    residual = points[:, 2] - (1.2 + 0.4 * points[:, 0])
    assert np.median(np.abs(residual)) < 0.003


def test_software_device_frames_align_to_colour_with_the_device_units():
    cam = SoftwareCamera()
    try:
        aligned = align_frameset(push_until_pair(cam), rs.align(rs.stream.color))
        assert aligned is not None
        index = int(aligned.rgb[0, 0, 2])
        assert aligned.depth_scale == pytest.approx(UNITS)
        k = aligned.intrinsics
        assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == pytest.approx(COLOR)
        assert aligned.depth.dtype == np.float32 and aligned.depth.shape == (H, W)
        assert np.array_equal(aligned.rgb, color_image(index))
        check_cloud(aligned.depth, k)
    finally:
        cam.close()


def test_camera_source_places_frames_with_the_vehicle_pose_and_reports_stalls():
    cam = SoftwareCamera()
    now = [10.0]
    state = VehicleState(np.array([1.0, 2.0, 1.5]), 0.7, 10.0, roll=0.02, pitch=-0.01)
    params = RealSenseParams(width=W, height=H, mount_translation=(0.1, 0.0, 0.05), mount_pitch_deg=10.0)
    source = RealSenseCamera(
        params, pose=lambda: state, clock=lambda: now[0], poll=cam.syncer.poll_for_frames
    )
    try:
        assert source.frame(now[0]) is None and source.waiting_since() == 10.0
        cam.push(1)
        cam.push(2)
        import time

        for _ in range(100):  # the syncer delivers asynchronously
            now[0] += 0.01
            frame = source.frame(now[0])
            if frame is not None and frame.rgb[0, 0, 2] == 2:
                break
            time.sleep(0.01)
        assert frame is not None and frame.rgb[0, 0, 2] == 2  # the newest frameset
        rot = rotation_rpy(state.roll, state.pitch, state.yaw)
        expected = optical_pose(state.position, rot, np.array([0.1, 0.0, 0.05]), np.radians(10.0))
        assert np.allclose(frame.T_world_optical, expected)
        arrived = source.waiting_since()
        assert arrived == frame.stamp
        now[0] += 1.5  # nothing new: the backend's camera rule sees 1.5 s without a frame
        assert source.waiting_since() == arrived
    finally:
        source.close()
        cam.close()


def test_a_recording_plays_back_through_the_pipeline(tmp_path):
    path = tmp_path / "d455.db3"
    cam = SoftwareCamera(record_to=path)
    first = push_until_pair(cam)
    for i in range(8):  # more pairs: the playback pipeline's own syncer may hold back a file's last ones
        cam.push(first.get_frame_number() + 1 + i)
    cam.close()
    del cam
    assert path.exists() and path.stat().st_size > 0
    clock = [0.0]
    source = RealSenseCamera(  # repeated, so a loaded machine that starts late still sees a pair
        RealSenseParams(playback=str(path), realtime_playback=False, repeat_playback=True),
        clock=lambda: clock[0],
    )
    try:
        assert source.depth_scale == pytest.approx(UNITS)  # read from the recorded device
        import time

        frame = None
        deadline = time.monotonic() + 10.0
        while frame is None and time.monotonic() < deadline:
            frame = source.frame(0.0)
            time.sleep(0.01)
        assert frame is not None
        k = frame.intrinsics
        assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == pytest.approx(COLOR)
        check_cloud(frame.depth, k)
    finally:
        source.close()
