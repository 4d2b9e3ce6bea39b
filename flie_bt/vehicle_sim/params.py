"""The loopback flight controller's parameters, and the MAVLink parameter protocol over them.

Only parameters whose behaviour the simulator implements are listed (reading one that would change
nothing would mislead the client): each entry names the rule it steers. Values start at the
flight-controller firmware's defaults unless :class:`~flie_bt.vehicle_sim.sim.FcParams` says otherwise.

Encoding follows each autopilot: PX4 sends integer parameters *bytewise* in PARAM_VALUE.param_value
(the int32's bytes reinterpreted as a float, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot
casts them to float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST). PARAM_REQUEST_LIST streams every
parameter; PARAM_REQUEST_READ answers one by name (or index when param_index >= 0); PARAM_SET stores the
value (converted to the parameter's own type, clamped to its range) and echoes it in PARAM_VALUE, as
both firmwares do. An unknown name in PARAM_SET or PARAM_REQUEST_READ gets no answer (the firmwares'
behaviour: the client's own timeout tells it).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from flie_bt.backends.mavlink.link import mavlink

INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


@dataclass
class Param:
    """One parameter: name (≤ 16 chars), MAVLink type, value, range and what it steers."""

    name: str
    kind: int
    value: float
    low: float
    high: float
    steers: str


def px4_params(
    *, takeoff_altitude: float, offboard_loss_timeout: float, disarm_after_land: float, hover_thrust: float
) -> list[Param]:
    """The PX4 parameters the simulator implements."""
    return [
        Param("COM_DISARM_LAND", REAL32, disarm_after_land, -1.0, 20.0, "auto-disarm after landing, s"),
        Param("COM_OF_LOSS_T", REAL32, offboard_loss_timeout, 0.0, 60.0, "offboard entry and loss, s"),
        Param("MAV_SYS_ID", INT32, 1, 1, 250, "MAVLink system id (read only here)"),
        Param("MIS_TAKEOFF_ALT", REAL32, takeoff_altitude, 0.0, 200.0, "NAV_TAKEOFF altitude, m"),
        Param("MPC_THR_HOVER", REAL32, hover_thrust, 0.1, 0.8, "hover thrust of attitude targets"),
    ]


def ardupilot_params(
    *, takeoff_altitude: float, disarm_after_land: float, hover_thrust: float
) -> list[Param]:
    """The ArduCopter parameters the simulator implements."""
    return [
        Param("DISARM_DELAY", INT32, round(disarm_after_land), 0, 127, "auto-disarm after landing, s"),
        Param("MOT_THST_HOVER", REAL32, hover_thrust, 0.125, 0.6875, "hover thrust of attitude targets"),
        Param("PILOT_TKOFF_ALT", REAL32, takeoff_altitude * 100.0, 0.0, 1000.0, "default take-off, cm"),
        Param("SYSID_THISMAV", INT32, 1, 1, 255, "MAVLink system id (read only here)"),
    ]


class ParamTable:
    """The parameters by name and index, with the autopilot's wire encoding."""

    def __init__(self, params: list[Param], bytewise: bool) -> None:
        self.params = sorted(params, key=lambda p: p.name)
        self.by_name = {p.name: p for p in self.params}
        self.bytewise = bytewise

    def __getitem__(self, name: str) -> float:
        return self.by_name[name].value

    def encode(self, param: Param) -> float:
        """PARAM_VALUE.param_value for ``param``."""
        if param.kind == INT32 and self.bytewise:
            return struct.unpack("<f", struct.pack("<i", int(param.value)))[0]
        return float(param.value)

    def decode(self, param: Param, wire: float) -> float:
        """The value a PARAM_SET carries for ``param``, in its own type."""
        if param.kind == INT32:
            return float(struct.unpack("<i", struct.pack("<f", wire))[0] if self.bytewise else round(wire))
        return float(wire)

    def set(self, name: str, wire: float) -> Param | None:
        """Apply a PARAM_SET; the parameter (None when unknown)."""
        param = self.by_name.get(name)
        if param is None:
            return None
        value = self.decode(param, wire)
        if value == value:  # NaN keeps the old value
            param.value = min(param.high, max(param.low, value))
        return param

    def value_message(self, param: Param) -> tuple[bytes, float, int, int, int]:
        """Arguments of ``param_value_send`` for ``param``."""
        index = self.params.index(param)
        return param.name.encode(), self.encode(param), param.kind, len(self.params), index

    def lookup(self, name: str, index: int) -> Param | None:
        """PARAM_REQUEST_READ's parameter: by index when ``index`` >= 0, else by name."""
        if index >= 0:
            return self.params[index] if index < len(self.params) else None
        return self.by_name.get(name)


def param_name(raw: bytes | str) -> str:
    """A param_id as sent (NUL-padded to 16 bytes, pymavlink may already have decoded it)."""
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]
