"""ROS 2 sources and sinks over real rclpy + Fast DDS on this machine (loopback, own domain): the PyBullet
vehicle publishes its camera and pose with the drivers' topics and QoS, the camera source pairs depth and
colour by stamp and converts; the mission-out publisher's topics carry a flown mission's content."""

import os
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")  # the `ros2` extra

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Float64, String
from visualization_msgs.msg import MarkerArray

from flie_bt import cli, mission_run, runner
from flie_bt.backends.pybullet import CameraParams, PybulletBackend, load_world
from flie_bt.perception.camera import CameraIntrinsics
from flie_bt.ros2 import convert
from flie_bt.ros2.camera import Ros2Camera
from flie_bt.ros2.loopback import VehiclePublisher
from flie_bt.ros2.mission_out import MissionPublisher
from flie_bt.ros2.node import LATCHED, RELIABLE, SENSOR, Ros2Node
from flie_bt.ros2.params import Ros2Params
from flie_bt.ros2.pose import Ros2Pose
from flie_bt.trees import load_mission_text

DOMAIN = 77  # away from a lab's default domain 0
WORLD = "missions/worlds/single_structure.yaml"
FLIE = (Path(__file__).parent / "data" / "scripted_flie.yaml").read_text(encoding="utf-8")


def wait_for(what, predicate, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def nodes():
    vehicle, companion = Ros2Node("loopback_vehicle", DOMAIN), Ros2Node("flie_bt", DOMAIN)
    yield vehicle, companion
    companion.close()
    vehicle.close()


# ------------------------------------------------------------------ conversions (no DDS)
def test_depth_encodings_round_trip_and_invalid_pixels_are_zero():
    depth = np.array([[0.0, 1.2344], [np.nan, 65.6]], dtype=np.float32)
    mm = convert.depth_from_image(convert.depth_image(depth, "16UC1", 1.5, "cam"))
    assert np.allclose(mm, [[0.0, 1.234], [0.0, 65.535]], atol=1e-6)  # whole millimetres, saturation
    m = convert.depth_from_image(convert.depth_image(depth, "32FC1", 1.5, "cam"))
    assert m[0, 1] == pytest.approx(1.2344) and m[1, 0] == 0.0
    with pytest.raises(ValueError, match="16UC1 millimetres or 32FC1"):
        convert.depth_from_image(Image(encoding="8UC1", height=1, width=1, step=1, data=b"\x00"))


def test_colour_step_padding_bgr_and_camera_info():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = convert.rgb_image(rgb[:, :, ::-1].copy(), 0.0, "cam")
    msg.encoding, msg.step = "bgr8", 12  # a padded row, as some drivers send
    msg.data = b"".join(bytes(msg.data[r * 9 : r * 9 + 9]) + b"\x00" * 3 for r in range(2))
    assert np.array_equal(convert.rgb_from_image(msg), rgb)
    k = CameraIntrinsics(64, 40, 50.0, 51.0, 31.5, 19.5)
    assert convert.intrinsics_from_info(convert.camera_info(k, 0.0, "cam")) == k


def test_quaternion_pose_and_cloud_round_trip():
    q = convert.quaternion_from_rpy(0.1, -0.2, 2.5)
    assert convert.rpy_from_quaternion(q) == pytest.approx((0.1, -0.2, 2.5))
    pts = np.random.default_rng(0).normal(size=(50, 3))
    assert convert.points_from_cloud2(convert.cloud2(pts, 3.0, "map")) == pytest.approx(pts, abs=1e-6)
    assert convert.stamp_seconds(convert.to_stamp(12.345678901)) == pytest.approx(12.345678901, abs=1e-9)


def test_params_validate_topics_frames_and_pose_type():
    with pytest.raises(ValueError, match="depth_topic"):
        Ros2Params(depth_topic="/camera/ depth")
    with pytest.raises(ValueError, match="pose_type"):
        Ros2Params(pose_type="tf")
    with pytest.raises(ValueError, match="world_frame"):
        Ros2Params(world_frame="9map")
    assert Ros2Params().topic("tree") == "/flie/tree"


# ------------------------------------------------------------------ loopback over Fast DDS
@pytest.fixture(scope="module")
def vehicle():
    backend = PybulletBackend(load_world(WORLD), camera=CameraParams(width=64, height=40), seed=0)
    backend.arm()
    backend.takeoff(1.5)
    backend.advance(4.0)
    yield backend
    backend.close()


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_the_pybullet_camera_over_ros2_is_the_pybullet_camera(nodes, vehicle, encoding):
    vehicle_node, companion = nodes
    params = Ros2Params(depth_topic=f"/camera/camera/depth_{encoding.lower()}")
    publisher = VehiclePublisher(vehicle_node.node, params, depth_encoding=encoding)
    camera = Ros2Camera(companion.node, params, pose=vehicle.state, clock=vehicle.time)
    truth = vehicle.frame()
    stamp = vehicle.time()

    def got_frame():
        publisher.publish_frame(truth, stamp)
        return camera.frame(stamp) is not None

    wait_for("a paired frame", got_frame)
    frame = camera.frame(stamp)
    valid = truth.depth > 0
    tol = 5e-4 if encoding == "16UC1" else 1e-6  # 16UC1 is whole millimetres
    assert np.abs(frame.depth[valid] - truth.depth[valid]).max() <= tol
    assert np.array_equal(frame.rgb, truth.rgb) and frame.intrinsics == truth.intrinsics
    assert np.allclose(frame.T_world_optical[:3, 3], truth.T_world_optical[:3, 3], atol=0.05)


def test_depth_and_colour_pair_only_within_the_stamp_tolerance(nodes, vehicle):
    vehicle_node, companion = nodes
    params = Ros2Params(depth_topic="/pair/depth", color_topic="/pair/color", camera_info_topic="/pair/info")
    publisher = VehiclePublisher(vehicle_node.node, params)
    camera = Ros2Camera(companion.node, params)
    f = vehicle.frame()
    depth_pub = vehicle_node.node.create_publisher(Image, "/pair/depth", SENSOR)
    for _ in range(20):  # colour and depth 0.1 s apart: never one frame
        publisher.info.publish(convert.camera_info(f.intrinsics, 1.0, "cam"))
        publisher.color.publish(convert.rgb_image(f.rgb, 1.0, "cam"))
        depth_pub.publish(convert.depth_image(f.depth, "16UC1", 1.1, "cam"))
        time.sleep(0.02)
    assert camera.frame(0.0) is None
    wait_for("a pair at 1.005 s", lambda: publisher.publish_frame(f, 1.005) or camera.frame(0.0) is not None)


@pytest.mark.parametrize("pose_type", ["pose", "odometry"])
def test_pose_in_rep_103_105(nodes, vehicle, pose_type):
    vehicle_node, companion = nodes
    params = Ros2Params(pose_topic=f"/mocap/{pose_type}", pose_type=pose_type)
    publisher = VehiclePublisher(vehicle_node.node, params)
    source = Ros2Pose(companion.node, params)
    state = vehicle.state()
    wait_for("a pose", lambda: publisher.publish_pose(state, 4.0) or source.latest() is not None)
    got = source.latest()
    assert got.position == pytest.approx(state.position) and got.yaw == pytest.approx(state.yaw)
    assert got.stamp == pytest.approx(4.0)
    if pose_type == "odometry":
        assert got.velocity == pytest.approx(state.velocity, abs=1e-9)
    other = vehicle_node.node.create_publisher(PoseStamped if pose_type == "pose" else Odometry,
                                               params.pose_topic, SENSOR)  # fmt: skip
    wrong = convert.pose_stamped([9, 9, 9], 0.0, 5.0, "odom")
    msg = wrong
    if pose_type == "odometry":
        msg = Odometry(header=wrong.header)
        msg.pose.pose = wrong.pose
    wait_for("a wrong-frame pose counted", lambda: other.publish(msg) or source.wrong_frame > 0)
    assert source.latest().position == pytest.approx(state.position)  # dropped


# ------------------------------------------------------------------ mission out
def test_mission_out_topics_carry_the_flown_mission(nodes, tmp_path):
    vehicle_node, companion = nodes
    params = Ros2Params(namespace="/flie_test")
    got: dict[str, list] = {}

    def listen(kind, name, qos):
        got[name] = []
        vehicle_node.node.create_subscription(kind, params.topic(name), got[name].append, qos)

    for kind, name, qos in [
        (String, "tree", LATCHED), (String, "outcome", LATCHED),
        (PointCloud2, "cloud/frame", RELIABLE), (PointCloud2, "cloud/merged", LATCHED),
        (PathMsg, "path/flown", LATCHED), (PathMsg, "path/views", LATCHED),
        (MarkerArray, "markers", RELIABLE),
        (Float64, "scene/gamma", RELIABLE), (Float64, "scene/threshold", RELIABLE),
    ]:  # fmt: skip
        listen(kind, name, qos)
    out = MissionPublisher(companion.node, params)
    wait_for("mission-out subscriptions matched", lambda: out.pub["outcome"].get_subscription_count() > 0)
    mission = load_mission_text(FLIE, str(tmp_path / "m.yaml"))
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    with open(os.devnull, "w") as stream:
        result = runner.run_mission(mission, backend, stream=stream, recorder=out)
    wait_for("the outcome", lambda: got["outcome"])
    assert got["outcome"][-1].data.startswith(result.outcome)
    assert "[o]" in got["tree"][-1].data or "[x]" in got["tree"][-1].data  # ascii statuses
    assert len(got["tree"]) >= 3  # on change, not every tick
    flown = got["path/flown"][-1]
    assert flown.header.frame_id == "map" and len(flown.poses) > 10
    steps = np.diff([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in flown.poses], axis=0)
    assert np.linalg.norm(steps, axis=1).min() >= 0.1 - 1e-9
    assert got["path/views"] and len(got["path/views"][-1].poses) >= 2
    frame_cloud = convert.points_from_cloud2(got["cloud/frame"][-1])
    merged = convert.points_from_cloud2(got["cloud/merged"][-1])
    assert len(frame_cloud) > 0 and len(merged) >= len(frame_cloud) * 0.5
    ids = {m.id for arr in got["markers"] for m in arr.markers}
    assert ids == {0, 1}  # POI and next view pose
    assert got["scene/gamma"] and len(got["scene/gamma"]) == len(got["scene/threshold"])
    assert all(0.0 <= g.data <= 1.0 for g in got["scene/gamma"])


def test_flie_bt_run_publishes_the_mission_when_asked_and_validates_the_section(nodes, tmp_path):
    vehicle_node, _ = nodes
    got = []
    vehicle_node.node.create_subscription(String, "/flie_cli/outcome", got.append, LATCHED)
    text = FLIE.replace(
        "  type: scripted\n",
        "  type: scripted\n  ros2: {publish: true, namespace: /flie_cli, domain_id: 77}\n",
    )
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    code = cli.main(["run", str(path), "--out", str(tmp_path / "run"), "--display", "none", "--no-plots"])
    assert code == 0
    wait_for("the CLI run's outcome on /flie_cli/outcome", lambda: got)
    assert got[-1].data.startswith("complete")
    assert (tmp_path / "run" / "summary.json").exists()  # the run recorder still recorded
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("namespace: /flie_cli", "namespace: /flie cli"), encoding="utf-8")
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "run2"), "--display", "none"]) != 0
