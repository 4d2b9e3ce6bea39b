"""ArduCopter flight modes: GUIDED for position setpoints, GUIDED_NOGPS for attitude targets.

ArduCopter's HEARTBEAT.custom_mode is the mode number itself, and MAV_CMD_DO_SET_MODE takes it in param2
(param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED). In GUIDED the vehicle takes off on MAV_CMD_NAV_TAKEOFF
(param7 = altitude above home) after arming; GUIDED_NOGPS climbs on the attitude target's thrust.
Tested against the loopback flight controller's ArduCopter flavour (``--autopilot ardupilot``), which
follows the mode numbers and the GUIDED take-off, not ArduCopter's failsafes.
"""

from __future__ import annotations

from dataclasses import dataclass

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

COPTER_MODES = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
    "SMART_RTL": 21,
    "GUIDED_NOGPS": 20,
}


def mode_name(mode: int) -> str:
    """The name of an ArduCopter mode number."""
    names = {v: k for k, v in COPTER_MODES.items()}
    return names.get(int(mode), f"UNKNOWN({mode})")


@dataclass(frozen=True)
class ArduPilot:
    """How the backend drives an ArduCopter flight controller."""

    name: str = "ardupilot"
    prestream_time: float = 0.0  # GUIDED needs no prior stream
    takeoff_command: bool = True  # GUIDED (position control) needs MAV_CMD_NAV_TAKEOFF after arming

    def offboard_mode(self, control: str) -> str:
        """GUIDED for position setpoints, GUIDED_NOGPS for attitude targets."""
        return "GUIDED_NOGPS" if control == "attitude" else "GUIDED"

    def land_mode(self) -> str:
        """The mode MAV_CMD_NAV_LAND switches to."""
        return "LAND"

    def mode_name(self, mode: int) -> str:
        """Readable mode."""
        return mode_name(mode)

    def is_mode(self, mode: int, name: str) -> bool:
        """True when custom_mode ``mode`` is ``name``."""
        return mode_name(mode) == name

    def set_mode_params(self, name: str) -> tuple[float, ...]:
        """MAV_CMD_DO_SET_MODE params for ``name``."""
        if name not in COPTER_MODES:
            raise ValueError(f"unknown ArduCopter mode {name!r}")
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(COPTER_MODES[name]), 0, 0, 0, 0, 0)
