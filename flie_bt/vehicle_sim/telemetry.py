"""The loopback flight controller's telemetry streams: what a MAVLink client needs to call it healthy.

Rates are PX4's defaults for an *onboard* link (``mavlink_main.cpp``, MAVLINK_MODE_ONBOARD; the mode
PX4 uses on its companion port), capped at the simulator's control rate (20 Hz: telemetry leaves once a
control period at most). ArduPilot streams the same set here (its SRx_ rates are set by the GCS).
SET_MESSAGE_INTERVAL changes a rate (0 = default, -1 = off); MAV_CMD_REQUEST_MESSAGE sends once.

The vehicle has a GNSS fix at a fixed origin (PX4 SITL's default home, Zürich): local ENU positions are
projected onto it (flat earth; the worlds are tens of metres). SYS_STATUS reports gyro, accelerometer,
magnetometer, absolute pressure, GPS and the pre-arm check present, enabled and healthy, so that a
client's health check (MAVSDK's ``health_all_ok``) passes; the pre-arm bit drops when the airframe has
failed. The battery is a 4S pack drained by the motors' thrust (:class:`Battery`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from flie_bt.backends.mavlink import enu_ned
from flie_bt.backends.mavlink.link import mavlink
from flie_bt.perception.camera import rotation_rpy
from flie_bt.platform import FlightState

ORIGIN_LAT, ORIGIN_LON, ORIGIN_ALT = 47.397742, 8.545594, 488.0  # deg, deg, m AMSL (PX4 SITL home)
EARTH_RADIUS = 6_378_137.0  # m (WGS-84 equatorial)

# Default rates, Hz (PX4 MAVLINK_MODE_ONBOARD; GPS_RAW_INT is "unlimited" there: at the GNSS rate, 10 Hz).
ONBOARD_RATES = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 5.0,
    "GPS_RAW_INT": 10.0,
    "ATTITUDE": 100.0,
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "GLOBAL_POSITION_INT": 50.0,
    "ALTITUDE": 10.0,
    "BATTERY_STATUS": 0.5,
    "HOME_POSITION": 0.5,
    "EXTENDED_SYS_STATE": 5.0,
    "ODOMETRY": 30.0,
}
# Sent only when asked for (MAV_CMD_REQUEST_MESSAGE) or given an interval.
ON_REQUEST = ("AUTOPILOT_VERSION",)

SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)


def message_id(name: str) -> int:
    """MAVLink message id of a message name."""
    return int(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"))


def geodetic(enu: np.ndarray) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a local ENU point (flat earth about the origin)."""
    lat = ORIGIN_LAT + math.degrees(enu[1] / EARTH_RADIUS)
    lon = ORIGIN_LON + math.degrees(enu[0] / (EARTH_RADIUS * math.cos(math.radians(ORIGIN_LAT))))
    return lat, lon, ORIGIN_ALT + float(enu[2])


@dataclass
class Battery:
    """A 4S LiPo: current grows with thrust (hover draws ``hover_current``), voltage falls with charge."""

    capacity_mah: float = 5000.0
    cells: int = 4
    hover_current: float = 18.0  # A at hover thrust
    idle_current: float = 0.5  # A disarmed (avionics)
    consumed_mah: float = 0.0
    current: float = 0.5

    def drain(self, thrust_ratio: float, armed: bool, dt: float) -> None:
        """Draw for ``dt`` s at ``thrust_ratio`` of hover thrust (current ∝ thrust^1.5: momentum theory)."""
        self.current = self.idle_current + (
            self.hover_current * max(0.0, thrust_ratio) ** 1.5 if armed else 0.0
        )
        self.consumed_mah += self.current * dt / 3.6

    @property
    def remaining(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def cell_voltage(self) -> float:
        """Loaded cell voltage, V (3.5 V empty .. 4.2 V full, 10 mΩ per cell)."""
        return 3.5 + 0.7 * self.remaining - 0.01 * self.current


class Streams:
    """Which messages go out when: interval per message id (None = off), next due time."""

    def __init__(self, rates: dict[str, float], period: float) -> None:
        self.period = period
        self.default = {message_id(n): 1.0 / r for n, r in rates.items()}
        self.interval: dict[int, float | None] = dict(self.default)
        self.due: dict[int, float] = dict.fromkeys(self.interval, 0.0)

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 the default, else microseconds."""
        if interval_us < 0:
            self.interval[msg_id] = None
        elif interval_us == 0:
            self.interval[msg_id] = self.default.get(msg_id)
        else:
            self.interval[msg_id] = interval_us * 1e-6
        self.due[msg_id] = 0.0

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL.interval_us: -1 off, else the effective interval (capped at the period)."""
        iv = self.interval.get(msg_id)
        return -1 if iv is None else round(max(iv, self.period) * 1e6)

    def take_due(self, now: float) -> list[int]:
        """The message ids due at ``now`` (their next time moved on)."""
        out = []
        for msg_id, iv in self.interval.items():
            if iv is not None and now >= self.due[msg_id] - 1e-9:
                out.append(msg_id)
                self.due[msg_id] = max(self.due[msg_id] + iv, now)
        return out


class Telemetry:
    """Builds and sends each stream's message from the simulator's state."""

    def __init__(self, sim: Any, rates: dict[str, float]) -> None:
        self.sim = sim
        self.streams = Streams(rates, sim.period)
        self.battery = Battery()
        self.home_enu = sim.airframe.state().position.copy()
        self._builders: dict[int, Callable[[Any, int, dict[str, Any]], None]] = {
            message_id(name): getattr(self, f"_{name.lower()}") for name in (*ONBOARD_RATES, *ON_REQUEST)
        }

    def can_send(self, msg_id: int) -> bool:
        """True when the message is one this flight controller produces."""
        return msg_id in self._builders

    def tick(self, dt: float) -> None:
        """One control period: drain the battery, send what is due."""
        sim = self.sim
        thrust = sim.airframe.command[3] / 9.81
        self.battery.drain(thrust, sim.armed, dt)
        due = self.streams.take_due(sim.time)
        if due:
            self.send(due)

    def send(self, msg_ids: list[int]) -> None:
        """Send these messages now (one state estimate for all of them)."""
        sim = self.sim
        est = sim.airframe.measure()  # fresh, as an estimator streams it (not the last control step's)
        ctx = {
            "est": est,
            "ms": round(sim.time * 1000.0),
            "pos": enu_ned.enu_to_ned(est.position + sim.glitch),
        }
        for msg_id in msg_ids:
            sim.send(lambda m, i=msg_id: self._builders[i](m, i, ctx))

    # ------------------------------------------------------------------ builders
    def _heartbeat(self, m: Any, _: int, __: dict[str, Any]) -> None:
        m.heartbeat_send(*self.sim.heartbeat_fields())

    def _sys_status(self, m: Any, _: int, __: dict[str, Any]) -> None:
        healthy = (
            SENSORS
            if self.sim.airframe.flight_state is not FlightState.FAILED
            else SENSORS & ~(mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        )
        b = self.battery
        m.sys_status_send(
            SENSORS, SENSORS, healthy, 250,
            round(b.cell_voltage * b.cells * 1000), round(b.current * 100), round(b.remaining * 100),
            0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def _battery_status(self, m: Any, _: int, __: dict[str, Any]) -> None:
        b = self.battery
        cells = [round(b.cell_voltage * 1000)] * b.cells + [65535] * (10 - b.cells)
        m.battery_status_send(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 2500, cells,
            round(b.current * 100), round(b.consumed_mah), -1, round(b.remaining * 100),
        )  # fmt: skip

    def _attitude(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        est = ctx["est"]
        roll, pitch, yaw = enu_ned.euler_enu_to_ned(est.roll, est.pitch, est.yaw)
        m.attitude_send(ctx["ms"], roll, pitch, yaw, *enu_ned.flu_to_frd(self.sim.airframe.body_rates))

    def _quaternion_ned(self, est: Any) -> list[float]:
        r_ned = enu_ned.rotation_enu_to_ned(rotation_rpy(est.roll, est.pitch, est.yaw))
        return [float(v) for v in enu_ned.quaternion_from_rotation(r_ned)]

    def _attitude_quaternion(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        q = self._quaternion_ned(ctx["est"])
        m.attitude_quaternion_send(ctx["ms"], *q, *enu_ned.flu_to_frd(self.sim.airframe.body_rates))

    def _local_position_ned(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        m.local_position_ned_send(ctx["ms"], *ctx["pos"], *enu_ned.enu_to_ned(ctx["est"].velocity))

    def _global_position_int(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        est = ctx["est"]
        lat, lon, alt = geodetic(est.position + self.sim.glitch)
        vel = enu_ned.enu_to_ned(est.velocity)
        heading = round(math.degrees(enu_ned.yaw_enu_to_ned(est.yaw)) % 360.0 * 100)
        rel = est.position[2] - self.home_enu[2]
        m.global_position_int_send(
            ctx["ms"], round(lat * 1e7), round(lon * 1e7), round(alt * 1000), round(rel * 1000),
            *(round(v * 100) for v in vel), heading,
        )  # fmt: skip

    def _gps_raw_int(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        est = ctx["est"]
        lat, lon, alt = geodetic(est.position)
        speed = float(np.linalg.norm(est.velocity[:2]))
        cog = round(math.degrees(math.atan2(est.velocity[0], est.velocity[1])) % 360.0 * 100)
        m.gps_raw_int_send(
            ctx["ms"] * 1000, mavlink.GPS_FIX_TYPE_3D_FIX, round(lat * 1e7), round(lon * 1e7),
            round(alt * 1000), 70, 90, round(speed * 100), cog, 14,
        )  # fmt: skip

    def _altitude(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        z = float(ctx["est"].position[2])
        amsl = ORIGIN_ALT + z
        clearance = z - self.sim.airframe.ground_z
        m.altitude_send(ctx["ms"] * 1000, amsl, amsl, z, z - self.home_enu[2], math.nan, clearance)

    def _home_position(self, m: Any, _: int, __: dict[str, Any]) -> None:
        lat, lon, alt = geodetic(self.home_enu)
        x, y, z = enu_ned.enu_to_ned(self.home_enu)
        m.home_position_send(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), x, y, z, [1.0, 0.0, 0.0, 0.0],
            0.0, 0.0, 0.0, round(self.sim.time * 1e6),
        )  # fmt: skip

    def _extended_sys_state(self, m: Any, _: int, __: dict[str, Any]) -> None:
        landed = {
            FlightState.DISARMED: mavlink.MAV_LANDED_STATE_ON_GROUND,
            FlightState.LANDED: mavlink.MAV_LANDED_STATE_ON_GROUND,
            FlightState.TAKING_OFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
            FlightState.FLYING: mavlink.MAV_LANDED_STATE_IN_AIR,
            FlightState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
        }.get(self.sim.airframe.flight_state, mavlink.MAV_LANDED_STATE_UNDEFINED)
        m.extended_sys_state_send(mavlink.MAV_VTOL_STATE_MC, landed)

    def _odometry(self, m: Any, _: int, ctx: dict[str, Any]) -> None:
        est = ctx["est"]
        r_ned = enu_ned.rotation_enu_to_ned(rotation_rpy(est.roll, est.pitch, est.yaw))
        q = [float(v) for v in enu_ned.quaternion_from_rotation(r_ned)]
        v_body = r_ned.T @ enu_ned.enu_to_ned(est.velocity)
        nan = [math.nan] * 21
        m.odometry_send(
            ctx["ms"] * 1000, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, *ctx["pos"], q,
            *v_body, *enu_ned.flu_to_frd(self.sim.airframe.body_rates), nan, nan,
        )  # fmt: skip

    def _autopilot_version(self, m: Any, _: int, __: dict[str, Any]) -> None:
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | (
                mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                if self.sim.autopilot == "px4"
                else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            )
        )
        version = (
            (1 << 24) | (15 << 16) | (0 << 8) | 255 if self.sim.autopilot == "px4" else (4 << 24) | (5 << 16)
        )
        m.autopilot_version_send(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)
