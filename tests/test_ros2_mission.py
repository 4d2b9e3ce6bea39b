"""End to end with sensors over ROS 2: the loopback flight controller in its own process publishes the
PyBullet vehicle's camera (16UC1 depth, colour, CameraInfo) and mocap pose on the realsense2_camera and
vrpn_mocap topics; the MAVLink backend flies the single-structure mission with ``camera_source: ros2``
and ``pose_source: ros2`` to the PyBullet outcome, and the mission-out topics are read back."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pymavlink")  # the `vehicle` extra
pytest.importorskip("rclpy")  # the `ros2` extra

from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from flie_bt.mission_run import backend_config, make_backend
from flie_bt.platform import FlightState
from flie_bt.ros2 import convert
from flie_bt.ros2.camera import Ros2Camera
from flie_bt.ros2.mission_out import MissionPublisher
from flie_bt.ros2.node import LATCHED, Ros2Node
from flie_bt.ros2.params import Ros2Params
from flie_bt.runner import run_mission
from flie_bt.trees import check_mission

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "missions" / "worlds" / "single_structure.yaml"
DOMAIN = 78


@pytest.fixture
def vehicle_sim():
    proc = subprocess.Popen(
        [sys.executable, "-m", "flie_bt.vehicle_sim", "--world", str(WORLD), "--mavlink", "udpin:127.0.0.1:0",
         "--channel", "127.0.0.1:0", "--ros2", "--ros2-domain", str(DOMAIN), "--ros2-camera-rate", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    line = proc.stdout.readline()
    assert line.startswith("vehicle-sim ready"), proc.stderr.read()
    fields = dict(item.split("=", 1) for item in line.split()[2:])
    yield fields["mavlink"], fields["channel"], proc
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def mission_for(tmp_path, mavlink, channel):
    import yaml

    base = yaml.safe_load((ROOT / "missions" / "single_structure.yaml").read_text(encoding="utf-8"))
    ours = yaml.safe_load((ROOT / "missions" / "single_structure_mavlink.yaml").read_text(encoding="utf-8"))
    base["backend"] = dict(
        ours["backend"], connection=mavlink, sim_channel=channel, camera_source="ros2", pose_source="ros2",
        ros2={"domain_id": DOMAIN, "publish": True, "camera_qos": "reliable"},
    )  # fmt: skip
    base["safety"] = ours["safety"]  # its one safety section: the runner's rules and the link's
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(base, sort_keys=False), encoding="utf-8")
    mission, errors, _ = check_mission(str(path))
    assert not errors, errors
    return mission


def test_the_shipped_ros2_mission_validates_and_differs_only_in_the_backend():
    import yaml

    mission, errors, _ = check_mission(str(ROOT / "missions" / "single_structure_ros2.yaml"))
    assert not errors and mission is not None
    ours = yaml.safe_load((ROOT / "missions" / "single_structure_ros2.yaml").read_text(encoding="utf-8"))
    base = yaml.safe_load((ROOT / "missions" / "single_structure_mavlink.yaml").read_text(encoding="utf-8"))
    assert {k: v for k, v in ours.items() if k != "backend"} == {
        k: v for k, v in base.items() if k != "backend"
    }
    assert ours["backend"]["camera_source"] == ours["backend"]["pose_source"] == "ros2"


def test_the_single_structure_mission_completes_with_sensors_over_ros2(tmp_path, vehicle_sim):
    mavlink, channel, proc = vehicle_sim
    mission = mission_for(tmp_path, mavlink, channel)
    backend = make_backend(backend_config(mission))
    assert isinstance(backend.camera, Ros2Camera)
    listener = Ros2Node("listener", DOMAIN)
    got = {"tree": [], "outcome": [], "merged": [], "views": []}
    params = Ros2Params()
    node = listener.node
    node.create_subscription(String, params.topic("tree"), got["tree"].append, LATCHED)
    node.create_subscription(String, params.topic("outcome"), got["outcome"].append, LATCHED)
    node.create_subscription(PointCloud2, params.topic("cloud/merged"), got["merged"].append, LATCHED)
    node.create_subscription(PathMsg, params.topic("path/views"), got["views"].append, LATCHED)
    out = MissionPublisher(backend.camera._owner.node, params)
    try:
        result = run_mission(mission, backend, display="none", recorder=out)
        assert result.outcome == "complete", (result.messages, backend.log[-10:])  # as the PyBullet run
        assert backend.flight_state in (FlightState.LANDED, FlightState.DISARMED)
        assert backend.events == [] and backend.failure is None
        assert backend.camera.frames > 10 and not backend.camera.errors
        assert backend.vision.received > 100  # the mocap pose, forwarded as VISION_POSITION_ESTIMATE
        deadline = time.monotonic() + 10
        while not got["outcome"] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert got["outcome"][-1].data.startswith("complete")
        assert "Inspect" in got["tree"][-1].data
        assert len(convert.points_from_cloud2(got["merged"][-1])) > 500
        assert len(got["views"][-1].poses) >= 4
        print(f"mission time {result.time:.1f} s, {backend.camera.frames} frames over ROS 2")
    finally:
        backend.close()
        listener.close()
    proc.terminate()
    log = proc.communicate(timeout=10)[1]
    assert "rejected" not in log
