"""The MAVLink connection to the flight controller: heartbeat, telemetry, commands and their ACKs.

Connection strings are pymavlink's (``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
``/dev/ttyACM0`` with ``baud``). The link is driven by its owner: :meth:`MavlinkLink.poll` reads every
pending message without blocking and :meth:`MavlinkLink.tick` sends the companion's 1 Hz HEARTBEAT
(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID). Times are the owner's clock (backend seconds), so
the same code runs on the wall clock and in lock-step with the loopback simulator.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2 (ODOMETRY, extensions) before pymavlink loads

from pymavlink import mavutil

mavlink = mavutil.mavlink

MAV_COMP_ID_ONBOARD_COMPUTER = 191


@dataclass
class FcStatus:
    """What the flight controller last told us (times on the owner's clock)."""

    system: int | None = None
    component: int = 1
    last_heartbeat: float | None = None
    heartbeats: int = 0
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    autopilot: int = 0
    landed_state: int = 0  # MAV_LANDED_STATE (0 undefined)
    attitude: Any = None  # the latest ATTITUDE message
    attitude_time: float | None = None
    position: Any = None  # the latest LOCAL_POSITION_NED message
    position_time: float | None = None
    odometry: Any = None  # the latest ODOMETRY message (MAV_FRAME_LOCAL_NED)
    odometry_time: float | None = None
    acks: dict[int, tuple[int, float]] = field(default_factory=dict)  # command -> (result, time)
    texts: list[str] = field(default_factory=list)  # STATUSTEXT received

    @property
    def armed(self) -> bool:
        """MAV_MODE_FLAG_SAFETY_ARMED in the last heartbeat."""
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


class MavlinkLink:
    """One MAVLink connection, as the companion computer sees it."""

    def __init__(
        self,
        address: str,
        *,
        source_system: int = 1,
        source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
        heartbeat_period: float = 1.0,
        baud: int = 921600,
    ) -> None:
        self.address = address
        self.heartbeat_period = heartbeat_period
        self.connection = mavutil.mavlink_connection(
            address, baud=baud, source_system=source_system, source_component=source_component
        )
        self.fc = FcStatus()
        self.sent: dict[str, int] = {}  # message name -> count (tests, diagnostics)
        self._next_heartbeat: float | None = None
        self._closed = False

    @property
    def mav(self) -> Any:
        """pymavlink's message encoder (``link.mav.xxx_send``)."""
        return self.connection.mav

    @property
    def target(self) -> tuple[int, int]:
        """(system, component) of the flight controller (1, 1 until its first heartbeat)."""
        return (self.fc.system or 1, self.fc.component)

    def poll(self, now: float) -> list[Any]:
        """Read every pending message (never blocks); update :attr:`fc`; return the messages."""
        out = []
        while True:
            try:
                msg = self.connection.recv_match(blocking=False)
            except (ConnectionError, OSError):  # e.g. ICMP port unreachable on UDP: nobody there yet
                break
            if msg is None:
                break
            out.append(msg)
            self._update(msg, now)
        return out

    def _update(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        fc = self.fc
        if kind == "HEARTBEAT":
            if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type == mavlink.MAV_TYPE_GCS:
                return  # another companion or a ground station, not the flight controller
            if fc.system is None:
                fc.system, fc.component = msg.get_srcSystem(), msg.get_srcComponent()
            fc.last_heartbeat = now
            fc.heartbeats += 1
            fc.base_mode, fc.custom_mode = msg.base_mode, msg.custom_mode
            fc.system_status, fc.autopilot = msg.system_status, msg.autopilot
        elif kind == "ATTITUDE":
            fc.attitude, fc.attitude_time = msg, now
        elif kind == "LOCAL_POSITION_NED":
            fc.position, fc.position_time = msg, now
        elif kind == "ODOMETRY":
            if msg.frame_id == mavlink.MAV_FRAME_LOCAL_NED:
                fc.odometry, fc.odometry_time = msg, now
        elif kind == "EXTENDED_SYS_STATE":
            fc.landed_state = msg.landed_state
        elif kind == "COMMAND_ACK":
            fc.acks[msg.command] = (msg.result, now)
        elif kind == "STATUSTEXT":
            fc.texts.append(str(msg.text))

    def heartbeat_age(self, now: float) -> float:
        """Seconds since the flight controller's last heartbeat (inf before the first)."""
        return float("inf") if self.fc.last_heartbeat is None else now - self.fc.last_heartbeat

    def tick(self, now: float) -> None:
        """Send the companion heartbeat when it is due (every ``heartbeat_period``)."""
        if self._next_heartbeat is None or now >= self._next_heartbeat - 1e-9:
            self.mav.heartbeat_send(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
            )
            self._count("HEARTBEAT")
            base = now if self._next_heartbeat is None else self._next_heartbeat
            self._next_heartbeat = max(base + self.heartbeat_period, now)

    def command(self, command: int, params: tuple[float, ...] = (), now: float = 0.0) -> None:
        """Send COMMAND_LONG (params padded to 7); forget an older ACK of the same command."""
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.fc.acks.pop(command, None)
        system, component = self.target
        self.mav.command_long_send(system, component, command, 0, *values)
        self._count("COMMAND_LONG")

    def ack(self, command: int) -> int | None:
        """MAV_RESULT of the last ACK of ``command`` since it was sent (None: not acknowledged yet)."""
        got = self.fc.acks.get(command)
        return None if got is None else got[0]

    def _count(self, name: str) -> None:
        self.sent[name] = self.sent.get(name, 0) + 1

    def count(self, name: str) -> None:
        """Record that a message ``name`` was sent (for the owner's diagnostics)."""
        self._count(name)

    def close(self) -> None:
        """Close the connection; safe to call twice."""
        if not self._closed:
            self._closed = True
            self.connection.close()
