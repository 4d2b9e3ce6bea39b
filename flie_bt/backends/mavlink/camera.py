"""Camera sources for the MAVLink backend: the loopback simulator's frames, or a RealSense.

A source offers ``frame(now) -> SensorFrame | None`` (never blocks for long), ``waiting_since() ->
float | None`` (backend time since which a frame is wanted and none has come: the camera-stall check
reads it) and ``close()``. The simulator renders on request, so its source asks for a frame when
``frame()`` is called and counts a stall only while a request stays unanswered; a RealSense streams,
so its source counts from the last frame that arrived.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from flie_bt.backends.mavlink.channel import ChannelClient, decode_frame
from flie_bt.platform import SensorFrame


class CameraSource(Protocol):
    """What the backend needs from a camera."""

    def frame(self, now: float) -> SensorFrame | None:
        """The latest frame (None when none is available)."""

    def waiting_since(self) -> float | None:
        """Backend time since which a frame is overdue (None: nothing overdue)."""

    def close(self) -> None:
        """Release the device."""


class SimCamera:
    """Frames from the loopback simulator's side channel, rendered at the simulator's current time.

    The first request waits up to ``timeout`` wall seconds (in lock-step the simulation is paused, so
    the frame is exactly what the PyBullet backend would render now). While a request is unanswered,
    later calls only look for its reply, so a stalled simulator costs no more waiting.
    """

    def __init__(self, client: ChannelClient, timeout: float = 2.0) -> None:
        self.client = client
        self.timeout = timeout
        self._pending: int | None = None
        self._since: float | None = None
        self.frames = 0

    def frame(self, now: float) -> SensorFrame | None:
        """Request a frame (or collect the pending one)."""
        if self.client.closed:
            self._since = now if self._since is None else self._since
            return None
        if self._pending is None:
            self._pending = self.client.request("frame")
            reply = self.client.wait(self._pending, self.timeout)
        else:
            self.client.poll(0.0)
            reply = self.client.take(self._pending)
        if reply is None:
            self._since = now if self._since is None else self._since
            return None
        self._pending = None
        self._since = None
        f = decode_frame(*reply)
        self.frames += 1
        return SensorFrame(f.depth, f.rgb, f.intrinsics, np.asarray(f.T_world_optical), now)

    def waiting_since(self) -> float | None:
        """Since when a request has been unanswered."""
        return self._since

    def close(self) -> None:
        """The channel is owned by the backend; nothing to release here."""
