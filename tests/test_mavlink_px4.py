"""PX4 custom_mode encoding and MAV_CMD_DO_SET_MODE parameters."""

import pytest

from flie_bt.backends.mavlink import px4


@pytest.mark.parametrize(
    ("name", "value"),
    [("MANUAL", 1 << 16), ("POSCTL", 3 << 16), ("OFFBOARD", 6 << 16), ("AUTO.LAND", (4 << 16) | (6 << 24))],
)
def test_custom_mode_round_trip(name, value):
    assert px4.custom_mode(name) == value
    assert px4.mode_name(value) == name


def test_set_mode_params_and_unknown_modes():
    assert px4.set_mode_params("AUTO.LOITER")[:3] == (1.0, 4.0, 3.0)
    assert px4.set_mode_params("OFFBOARD")[:3] == (1.0, 6.0, 0.0)
    with pytest.raises(ValueError):
        px4.custom_mode("OFFBOARD.LAND")
    with pytest.raises(ValueError):
        px4.custom_mode("HOVER")
    assert px4.mode_name(99 << 16).startswith("UNKNOWN")


def test_adapter():
    a = px4.Px4()
    assert a.offboard_mode("attitude") == a.offboard_mode("position") == "OFFBOARD"
    assert a.prestream_time > 1.0 and not a.takeoff_command
    assert a.is_mode(px4.custom_mode("OFFBOARD"), "OFFBOARD")
