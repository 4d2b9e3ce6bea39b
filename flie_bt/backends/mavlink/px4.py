"""PX4 flight modes as MAVLink carries them, and what the companion must do to fly in OFFBOARD.

PX4 packs its mode into HEARTBEAT.custom_mode as ``main << 16 | sub << 24`` (px4_custom_mode.h) and takes
MAV_CMD_DO_SET_MODE with param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = main, param3 = sub.
OFFBOARD needs a setpoint stream (> 2 Hz) *before* it can be engaged and drops out when the stream stops
(docs.px4.io, "Offboard Mode"): the backend streams for :attr:`Px4.prestream_time` first.
"""

from __future__ import annotations

from dataclasses import dataclass

MAV_CMD_DO_SET_MODE = 176
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

MAIN_MODES = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
AUTO_SUB_MODES = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}


def custom_mode(name: str) -> int:
    """HEARTBEAT.custom_mode of a mode name (``"OFFBOARD"``, ``"AUTO.LAND"``, ...)."""
    main, _, sub = name.upper().partition(".")
    if main not in MAIN_MODES or (sub and (main != "AUTO" or sub not in AUTO_SUB_MODES)):
        raise ValueError(f"unknown PX4 mode {name!r}")
    return (MAIN_MODES[main] << 16) | ((AUTO_SUB_MODES[sub] if sub else 0) << 24)


def mode_name(mode: int) -> str:
    """The name of a custom_mode value (``"UNKNOWN(n)"`` when PX4 would not send it)."""
    main, sub = (mode >> 16) & 0xFF, (mode >> 24) & 0xFF
    mains = {v: k for k, v in MAIN_MODES.items()}
    if main not in mains:
        return f"UNKNOWN({mode})"
    if mains[main] == "AUTO":
        subs = {v: k for k, v in AUTO_SUB_MODES.items()}
        return f"AUTO.{subs.get(sub, sub)}"
    return mains[main]


def set_mode_params(name: str) -> tuple[float, ...]:
    """COMMAND_LONG params 1..7 of MAV_CMD_DO_SET_MODE for ``name``."""
    mode = custom_mode(name)
    return (
        float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        float((mode >> 16) & 0xFF),
        float(mode >> 24),
        0,
        0,
        0,
        0,
    )


@dataclass(frozen=True)
class Px4:
    """How the backend drives a PX4 flight controller."""

    name: str = "px4"
    prestream_time: float = 1.2  # s of setpoints before asking for OFFBOARD ("above 2 Hz for > 1 s")
    takeoff_command: bool = False  # OFFBOARD takes off on setpoints alone

    def offboard_mode(self, control: str) -> str:
        """The mode the companion flies in (both control modes: OFFBOARD)."""
        return "OFFBOARD"

    def land_mode(self) -> str:
        """The mode MAV_CMD_NAV_LAND switches to (an expected mode change, not a takeover)."""
        return "AUTO.LAND"

    def mode_name(self, mode: int) -> str:
        """Readable mode."""
        return mode_name(mode)

    def is_mode(self, mode: int, name: str) -> bool:
        """True when custom_mode ``mode`` is ``name``."""
        return mode_name(mode) == name

    def set_mode_params(self, name: str) -> tuple[float, ...]:
        """MAV_CMD_DO_SET_MODE params."""
        return set_mode_params(name)
