"""An independent MAVLink client (MAVSDK, the native binding from PyPI) flies the loopback flight
controller in both flavours: connect, health all OK, parameters, arm, take off, offboard by position,
by velocity and by position+velocity, land, disarm. The simulator runs in its own process in free-run
(MAVSDK keeps wall time), as a user would start it from a second terminal."""

import subprocess
import sys
import time

import pytest

pytest.importorskip("pymavlink")  # the `vehicle` extra
mavsdk = pytest.importorskip("mavsdk")  # the `test` extra (vehicle-test)

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

WORLD = "missions/worlds/single_structure.yaml"


@pytest.fixture(params=["px4", "ardupilot"])
def vehicle(request):
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "flie_bt.vehicle_sim", "--world", WORLD, "--mavlink", "udpin:127.0.0.1:0",
            "--channel", "127.0.0.1:0", "--free-run", "--autopilot", request.param, "--camera-size", "64x40",
        ],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    line = proc.stdout.readline()
    assert line.startswith("vehicle-sim ready"), proc.stderr.read()
    address = line.split("mavlink=")[1].split()[0]  # udpout:127.0.0.1:PORT
    mav = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mav.add_any_connection("udpout://" + address.split(":", 1)[1])
    system = mav.first_autopilot(20.0)
    assert system is not None, "MAVSDK found no autopilot"
    yield request.param, system
    mav.destroy()
    proc.terminate()
    log = proc.communicate(timeout=10)[1]
    print(log)


def wait_for(what, predicate, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def near(telemetry, north, east, down, tol=0.3):
    p = telemetry.position_velocity_ned().position
    return abs(p.north_m - north) < tol and abs(p.east_m - east) < tol and abs(p.down_m - down) < tol


def test_mavsdk_flies_the_loopback_flight_controller(vehicle):
    flavour, system = vehicle
    telemetry, action, offboard, param = Telemetry(system), Action(system), Offboard(system), Param(system)

    wait_for("health all OK", telemetry.health_all_ok, 15.0)
    health = telemetry.health()
    assert health.is_armable and health.is_global_position_ok and health.is_home_position_ok
    battery = telemetry.battery()
    assert 14.0 < battery.voltage_v < 16.9 and battery.remaining_percent > 90

    name = "MIS_TAKEOFF_ALT" if flavour == "px4" else "PILOT_TKOFF_ALT"
    default = 2.5 if flavour == "px4" else 250.0
    assert param.get_param_float(name) == pytest.approx(default)
    param.set_param_float(name, default * 0.8)
    assert param.get_param_float(name) == pytest.approx(default * 0.8)
    action.set_takeoff_altitude(2.0)

    action.arm()
    wait_for("armed", telemetry.armed, 5.0)
    action.takeoff()
    wait_for("take-off to 2 m", lambda: telemetry.position_velocity_ned().position.down_m < -1.8, 30.0)
    home_down = telemetry.home().relative_altitude_m
    assert home_down == pytest.approx(0.0)
    if flavour == "px4":
        wait_for("AUTO.LOITER after take-off", lambda: telemetry.flight_mode() == FlightMode.HOLD, 10.0)

    here = telemetry.position_velocity_ned().position
    offboard.set_position_ned(PositionNedYaw(here.north_m, here.east_m, here.down_m, 0.0))
    offboard.start()  # PX4: one recent setpoint suffices (COM_OF_LOSS_T), not a second of them
    wait_for("OFFBOARD", lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5.0)
    offboard.set_position_ned(PositionNedYaw(1.0, 0.0, -2.5, 0.0))
    wait_for("position setpoint reached", lambda: near(telemetry, 1.0, 0.0, -2.5), 30.0)

    offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.5, 0.0, 0.0))
    wait_for("flying east by velocity", lambda: telemetry.position_velocity_ned().position.east_m > 1.0, 30.0)
    offboard.set_position_velocity_ned(
        PositionNedYaw(0.0, 0.0, -2.0, 0.0), VelocityNedYaw(0.0, 0.0, 0.0, 0.0)
    )
    wait_for("position+velocity setpoint reached", lambda: near(telemetry, 0.0, 0.0, -2.0), 30.0)
    assert telemetry.flight_mode() == FlightMode.OFFBOARD  # no setpoint was rejected as offboard loss

    offboard.stop()
    action.land()
    wait_for("landed", lambda: telemetry.landed_state() == LandedState.ON_GROUND, 40.0)
    action.disarm()
    wait_for("disarmed", lambda: not telemetry.armed(), 10.0)
