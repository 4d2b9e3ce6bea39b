"""ArduCopter modes: GUIDED for position, GUIDED_NOGPS for attitude; DO_SET_MODE parameters."""

import pytest

from flie_bt.backends.mavlink import ardupilot


def test_modes():
    a = ardupilot.ArduPilot()
    assert a.offboard_mode("position") == "GUIDED" and a.offboard_mode("attitude") == "GUIDED_NOGPS"
    assert a.set_mode_params("GUIDED")[:2] == (1.0, 4.0)
    assert a.set_mode_params("GUIDED_NOGPS")[:2] == (1.0, 20.0)
    assert a.is_mode(9, "LAND") and a.mode_name(5) == "LOITER" and a.mode_name(99).startswith("UNKNOWN")
    assert a.takeoff_command and a.prestream_time == 0.0
    with pytest.raises(ValueError):
        a.set_mode_params("OFFBOARD")
