"""How time passes for the MAVLink backend: the wall clock (a real vehicle) or lock-step with the
loopback simulator.

Both offer ``now()`` and ``wait_until(t, pump)``; ``pump`` (the backend's message handling) is called
while waiting, so telemetry keeps flowing. :class:`LockstepClock` asks the simulator to advance to ``t``
over the side channel and waits for it; if the simulator stops answering (killed, hung) it falls back to
the wall clock, so that link-loss safety still sees time pass.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from flie_bt.backends.mavlink.channel import ChannelClient


class WallClock:
    """Monotonic seconds since construction; waiting sleeps in short slices, pumping messages."""

    lockstep = False

    def __init__(self, slice_s: float = 0.005) -> None:
        self._t0 = time.monotonic()
        self.slice_s = slice_s

    def now(self) -> float:
        """Seconds since start."""
        return time.monotonic() - self._t0

    def wait_until(self, t: float, pump: Callable[[], None]) -> None:
        """Sleep until ``now() >= t``, calling ``pump`` at least every ``slice_s``."""
        while True:
            pump()
            left = t - self.now()
            if left <= 0:
                return
            time.sleep(min(self.slice_s, left))


class LockstepClock:
    """The simulator's clock: it moves only when :meth:`wait_until` asks the simulator to step."""

    lockstep = True

    def __init__(self, client: ChannelClient, start: float, step_timeout: float = 2.0) -> None:
        self.client = client
        self.step_timeout = step_timeout
        self._t = float(start)
        self.degraded = False  # True once the simulator stopped answering (the wall clock took over)
        self.timeouts = 0

    def now(self) -> float:
        """Simulated seconds."""
        return self._t

    def wait_until(self, t: float, pump: Callable[[], None]) -> None:
        """Let the simulator run to ``t``; then read what it sent."""
        if t <= self._t:
            pump()
            return
        if not self.degraded and not self.client.closed:
            reply = self.client.call("step", self.step_timeout, until=t)
            if reply is not None and reply[0].get("op") == "time":
                self._t = max(self._t, float(reply[0]["time"]))
                pump()
                return
            self.timeouts += 1
            self.degraded = True
        # the simulator is gone: let wall time pass instead
        deadline = time.monotonic() + (t - self._t)
        while time.monotonic() < deadline:
            pump()
            time.sleep(min(0.005, max(0.0, deadline - time.monotonic())))
        self._t = t
        pump()
