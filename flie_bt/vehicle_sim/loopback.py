"""A bare MAVLink client of the loopback simulator, for conformance tests and for poking at it by hand.

It speaks plain pymavlink (no backend logic) and steps the lock-step clock itself::

    sim = VehicleSim(world).start()
    fc = RawClient(sim)
    fc.step(1.0)                      # one simulated second; telemetry collected in fc.messages
    fc.command(400, 1)                # arm; fc.ack(400) -> MAV_RESULT
"""

from __future__ import annotations

from typing import Any

from flie_bt.backends.mavlink.channel import ChannelClient
from flie_bt.backends.mavlink.link import mavlink, mavutil


class RawClient:
    """MAVLink + side channel, stepping the simulator ``period`` seconds at a time."""

    def __init__(self, sim: Any, period: float = 0.05) -> None:
        self.mav = mavutil.mavlink_connection(sim.mavlink_address, source_system=1, source_component=191)
        self.channel = ChannelClient(sim.channel_address)
        hello = self.channel.call("hello", 5.0)
        assert hello is not None, "no hello from the simulator"
        self.time = float(hello[0]["time"])
        self.period = period
        self.messages: list[Any] = []
        self.acks: dict[int, int] = {}
        self.mav.mav.heartbeat_send(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
        )

    def step(self, duration: float, each: Any = None) -> None:
        """Advance ``duration`` simulated seconds; ``each()`` is called before every period (setpoints)."""
        n = max(1, round(duration / self.period))
        for _ in range(n):
            if each is not None:
                each()
            reply = self.channel.call("step", 5.0, until=self.time + self.period)
            assert reply is not None, "the simulator did not step"
            self.time = float(reply[0]["time"])
            self.drain()

    def drain(self) -> None:
        """Collect what has arrived."""
        while True:
            msg = self.mav.recv_match(blocking=False)
            if msg is None:
                return
            self.messages.append(msg)
            if msg.get_type() == "COMMAND_ACK":
                self.acks[msg.command] = msg.result

    def last(self, kind: str) -> Any:
        """The latest message of a type (None if none)."""
        for msg in reversed(self.messages):
            if msg.get_type() == kind:
                return msg
        return None

    def command(self, command: int, *params: float) -> None:
        """COMMAND_LONG to the flight controller (params padded to 7)."""
        self.acks.pop(command, None)
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.mav.mav.command_long_send(1, 1, command, 0, *values)

    def close(self) -> None:
        """Close both connections."""
        self.channel.close()
        self.mav.close()
