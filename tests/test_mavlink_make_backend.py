"""Building the MAVLink backend from a mission's backend section: checked keys, sections, the CLI hook."""

import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.backends.mavlink import SECTIONS, MavlinkBackend, backend_factory, make_backend, parse_config
from flie_bt.backends.mavlink.camera import SimCamera
from flie_bt.backends.pybullet import CameraParams
from flie_bt.config.errors import MissionErrors
from flie_bt.vehicle_sim.sim import VehicleSim

WORLD = "missions/worlds/single_structure.yaml"


def test_defaults_and_sections():
    params, safety, realsense, nmpc = parse_config({"type": "mavlink", "tick_period": 0.05})
    assert params.connection.startswith("udpout:") and params.control == "position"
    assert safety.heartbeat_timeout == 1.5 and safety.camera_timeout == 1.0
    assert (realsense.width, realsense.height, realsense.fps) == (848, 480, 30)
    assert nmpc is None  # the backend's own default (dt = 1 / control_rate)
    assert set(SECTIONS) == {"safety", "realsense", "nmpc", "ros2"}
    assert params.camera_source == "auto" and params.pose_source == "fc"


def test_the_ros2_section_is_validated_like_every_other_key():
    parse_config({"camera_source": "ros2", "pose_source": "ros2", "ros2": {"pose_type": "odometry"}})
    with pytest.raises(MissionErrors) as info:
        parse_config(
            {"pose_source": "vicon", "ros2": {"depth_topc": "/d", "pose_type": "tf", "mount_pitch_deg": "x"}}
        )
    text = str(info.value)
    assert "backend.pose_source" in text and "fc or ros2" in text
    assert "backend.ros2.depth_topc" in text and "depth_topic" in text  # the nearest valid key
    assert "backend.ros2.mount_pitch_deg" in text
    with pytest.raises(MissionErrors, match="pose_type 'tf'"):
        parse_config({"ros2": {"pose_type": "tf"}})


def test_values_are_converted_and_nested_dataclasses_built():
    params, safety, realsense, nmpc = parse_config(
        {
            "control": "attitude",
            "control_rate": 25,
            "hover_thrust": "4.5e-1",
            "safety": {"geofence_min": [-1, -1, 0], "geofence_max": [1, 1, 2]},
            "realsense": {"mount_translation": [0.1, 0, 0.02]},
            "nmpc": {"horizon": 15, "model": {"tau_roll": 0.25}},
        }
    )
    assert params.control_rate == 25.0 and params.hover_thrust == 0.45
    assert safety.geofence_max == (1.0, 1.0, 2.0) and realsense.mount_translation == (0.1, 0.0, 0.02)
    assert nmpc.horizon == 15 and nmpc.model.tau_roll == 0.25 and nmpc.dt == pytest.approx(0.04)


def test_every_bad_key_is_named():
    with pytest.raises(MissionErrors) as info:
        parse_config({"conection": "x", "safety": {"hold": 1.0, "camera_timeout": "soon"}, "realsense": 3})
    text = str(info.value)
    assert "backend.conection" in text and "did you mean 'connection'" in text
    assert "backend.safety.hold" in text and "hold_time" in text
    assert "backend.safety.camera_timeout" in text and "expected a number" in text
    assert "backend.realsense" in text and "expected a mapping" in text
    with pytest.raises(MissionErrors, match="not a control"):
        parse_config({"control": "rates"})
    with pytest.raises(MissionErrors, match="camera_source"):
        parse_config({"camera_source": "webcam"})


def test_the_link_rules_come_from_the_missions_safety_section():
    mission_safety = {"heartbeat_timeout": 3.0, "hold_time": 2.0, "seen_space": False}
    mission_safety |= {"geofence_min": [-1.0, -1.0, 0.0], "geofence_max": [1.0, 1.0, 2.0]}
    _, safety, _, _ = parse_config({"type": "mavlink"}, mission_safety)
    assert (safety.heartbeat_timeout, safety.hold_time, safety.camera_timeout) == (3.0, 2.0, 1.0)
    assert safety.fence is not None and safety.fence.upper == (1.0, 1.0, 2.0)  # one fence: runner and link


def test_backend_safety_still_takes_the_link_keys_each_in_one_place_only():
    _, safety, _, _ = parse_config({"safety": {"camera_timeout": 2.0}}, {"hold_time": 0.5})
    assert safety.camera_timeout == 2.0 and safety.hold_time == 0.5
    with pytest.raises(MissionErrors) as info:
        parse_config({"safety": {"hold_time": 1.0, "clearance": 0.3}}, {"hold_time": 0.5})
    text = str(info.value)
    assert "backend.safety.hold_time" in text and "set both in the mission's safety: section" in text
    assert "backend.safety.clearance" in text and "a rule of the run, not of the link" in text


def test_validation_names_a_safety_key_given_twice_with_its_line():
    from flie_bt.trees import load_mission_text

    text = "backend:\n  type: mavlink\n  safety:\n    hold_time: 1.0\n"
    text += "safety: {hold_time: 2.0}\ntree: Success\n"
    with pytest.raises(MissionErrors) as info:
        load_mission_text(text, "m.yaml")
    assert "m.yaml:4:5: error: backend.safety.hold_time" in str(info.value)
    with pytest.raises(MissionErrors, match=r"backend\.safety\.seen_space"):
        load_mission_text(text.replace("hold_time: 1.0", "seen_space: false"), "m.yaml")


@pytest.fixture
def sim():
    vehicle = VehicleSim(WORLD, camera=CameraParams(width=32, height=20)).start()
    yield vehicle
    vehicle.stop()


def test_make_backend_connects_with_the_simulated_camera(sim):
    backend = make_backend({"connection": sim.mavlink_address, "sim_channel": sim.channel_address})
    try:
        assert isinstance(backend, MavlinkBackend) and isinstance(backend.camera, SimCamera)
        assert backend.frame().depth.shape == (20, 32)
    finally:
        backend.close()


def test_the_cli_factory_takes_the_backend_section(sim, tmp_path):
    from flie_bt.mission_run import backend_config
    from flie_bt.trees import check_mission

    text = (
        "version: 1\n"
        "backend:\n"
        "  type: flie_bt.backends.mavlink:backend_factory\n"
        f"  connection: {sim.mavlink_address}\n"
        f"  sim_channel: {sim.channel_address}\n"
        "  control: attitude\n"
        "tree:\n"
        "  sequence: {children: [GatherPose]}\n"
    )
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    path.write_text(text + "safety: {hold_time: 0.7}\n", encoding="utf-8")
    mission, errors, _ = check_mission(str(path))
    assert not errors
    backend = backend_factory(backend_config(mission))
    try:
        assert backend.params.control == "attitude"
        assert backend.safety.params.hold_time == 0.7  # the mission's safety: section reaches the link
    finally:
        backend.close()


def test_a_missing_realsense_is_reported_and_the_link_released(sim):
    """No camera here: "no device" where pyrealsense2 loads, else the library's own reason and its fix."""
    with pytest.raises(RuntimeError, match=r"(?i)no device|apt-get install libusb-1\.0-0"):
        make_backend(
            {
                "connection": sim.mavlink_address,
                "sim_channel": sim.channel_address,
                "camera_source": "realsense",
            }
        )
