"""RealSense camera source for the real-vehicle backend (pyrealsense2; Debian/Ubuntu need libusb-1.0-0).

:class:`~flie_bt.backends.realsense.source.RealSenseCamera` streams depth and colour (848 x 480, 30 Hz by
default), aligns depth to colour with ``rs.align``, and reads the intrinsics and the depth scale from
the device (or from a recording, or from a ``software_device`` in tests); the camera's mounting on the
body (the extrinsics) comes from the mission. See docs/vehicle.md.
"""

from flie_bt.backends.realsense.source import (
    AlignedFrame,
    RealSenseCamera,
    RealSenseParams,
    align_frameset,
    intrinsics_from_rs,
)

__all__ = ["AlignedFrame", "RealSenseCamera", "RealSenseParams", "align_frameset", "intrinsics_from_rs"]
