"""run.mcap: what `flie-bt run` records for Foxglove, read back with the `mcap` reader library.

Flown as a user flies it (subprocesses of `flie-bt run`) on the scripted backend's whole FLIE mission
(~2 s): channels and schemas, message counts against telemetry.csv and tree.log, a pose against its
telemetry row, runner messages at their mission time, a killed run's file readable up to its last
chunk, the file rebuilt by `flie-bt report` for a run without one, and the shipped layout.
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap_read import decode, read_mcap, read_stream

from flie_bt.report.events import Message, MissionEvents, RunStart
from flie_bt.report.foxglove_layout import LAYOUT_FILE, layout_json
from flie_bt.report.mcap_rebuild import parse_tree_log
from flie_bt.report.mcap_sink import TOPICS
from flie_bt.report.telemetry import read_telemetry

ROOT = Path(__file__).parent.parent
FLIE = (Path(__file__).parent / "data" / "scripted_flie.yaml").read_text(encoding="utf-8")
CAMERA_TOPICS = {"/flie/camera/rgb", "/flie/camera/depth", "/flie/camera/calibration", "/flie/cloud"}


def flie_bt(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flie_bt", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "flie.yaml"
    path.write_text(FLIE)
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, mission) -> Path:
    out = tmp_path_factory.mktemp("runs") / "run"
    result = flie_bt("run", str(mission), "--out", str(out), "--display", "none", "--no-plots")
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def recording(run_dir):
    return read_mcap(run_dir / "run.mcap")


def test_every_channel_with_its_schema(recording):
    assert recording.topics() == {
        topic: (schema, "json" if schema.startswith("flie.") else "protobuf")
        for topic, schema in TOPICS.items()
    }
    for m in recording.on("/flie/telemetry")[:1] + recording.on("/flie/tree")[:1]:
        assert json.loads(m.schema.data)["type"] == "object"  # a JSON schema Foxglove can read


def test_message_counts_follow_the_recorded_files(run_dir, recording):
    tel = read_telemetry(run_dir / "telemetry.csv")
    assert len(recording.on("/flie/telemetry")) == len(tel) > 500
    transforms = [decode(m) for m in recording.on("/tf")]
    bodies = [tf for tf in transforms if tf.child_frame_id == "base"]
    cameras = [tf for tf in transforms if tf.child_frame_id == "camera"]
    assert len(bodies) == len(tel)
    frames = len(recording.on("/flie/camera/rgb"))
    assert frames > 10 and len(cameras) == frames == len(recording.on("/flie/camera/depth"))
    assert len(recording.on("/flie/cloud")) == frames
    assert len(recording.on("/flie/scene")) == int(np.isfinite(tel["similarity"]).sum()) > 5
    assert len(recording.on("/flie/standoff")) == int(np.isfinite(tel["dist_poi"]).sum())
    snapshots = (run_dir / "tree.log").read_text().count("--- t=")
    assert len(recording.on("/flie/tree")) == snapshots >= 5
    assert recording.statistics.message_count == len(recording.messages)
    view_poses = decode(recording.on("/flie/view_poses")[-1]).entities[0].arrows
    assert len(view_poses) == int(tel["view_pose"].max()) > 10


def test_a_pose_matches_its_telemetry_row(run_dir, recording):
    tel = read_telemetry(run_dir / "telemetry.csv")
    bodies = [m for m in recording.on("/tf") if decode(m).child_frame_id == "base"]
    i = len(tel) // 2
    msg = bodies[i]
    tf = decode(msg)
    assert msg.log_time == round(tel["t"][i] * 1e9)  # simulated time, not the wall clock
    assert tf.timestamp.seconds + tf.timestamp.nanos * 1e-9 == pytest.approx(tel["t"][i], abs=1e-9)
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == pytest.approx(
        (tel["x"][i], tel["y"][i], tel["z"][i]), abs=1e-12
    )
    q = tf.rotation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))
    assert yaw == pytest.approx(tel["yaw"][i], abs=1e-9)
    row = recording.on("/flie/telemetry")[i].json()
    assert row["t"] == tel["t"][i] and row["behaviour"] == tel["behaviour"][i]
    assert row["x"] == tel["x"][i] and row["cmd_yaw"] == pytest.approx(tel["cmd_yaw"][i])


def test_camera_frames_images_and_clouds_decode(recording):
    import cv2

    rgb = decode(recording.on("/flie/camera/rgb")[5])
    image = cv2.imdecode(np.frombuffer(rgb.data, np.uint8), cv2.IMREAD_COLOR)
    assert rgb.format == "jpeg" and image.shape == (100, 160, 3) and rgb.frame_id == "camera"
    depth = decode(recording.on("/flie/camera/depth")[5])
    mm = np.frombuffer(depth.data, "<u2").reshape(depth.height, depth.width)
    assert depth.encoding == "16UC1" and mm.shape == (100, 160) and 400 < np.median(mm[mm > 0]) < 6000
    calibration = decode(recording.on("/flie/camera/calibration")[5])
    assert (calibration.width, calibration.height) == (160, 100) and calibration.K[8] == 1.0
    cloud = decode(recording.on("/flie/cloud")[5])
    points = np.frombuffer(cloud.data, "<f4").reshape(-1, 3)
    assert cloud.point_stride == 12 and cloud.frame_id == "world" and len(points) > 50
    merged = decode(recording.on("/flie/cloud/merged")[0])
    assert len(merged.data) // 12 > 1000


def test_tree_changes_carry_every_node_and_a_log_line(run_dir, recording):
    first = recording.on("/flie/tree")[1].json()
    names = [n["name"] for n in first["nodes"]]
    assert names[0] == "FlieMission" and "Inspect" in names and first["nodes"][0]["depth"] == 0
    assert {n["status"] for n in first["nodes"]} <= {"RUNNING", "SUCCESS", "FAILURE", "INVALID"}
    logs = [decode(m).message for m in recording.on("/flie/log")]
    assert any(text.startswith("tree RUNNING, active Inspect") for text in logs)
    assert logs[-1] == "outcome: complete"
    parsed = parse_tree_log(run_dir / "tree.log")  # the file's snapshots, as the rebuild reads them
    assert [(n.name, n.status) for n in parsed[1].nodes] == [(n["name"], n["status"]) for n in first["nodes"]]


def test_runner_messages_are_logged_at_their_mission_time(tmp_path, mission):
    out = tmp_path / "limited"
    result = flie_bt(
        "run", str(mission), "--out", str(out), "--display", "none", "--no-plots", "--max-time", "8"
    )
    assert result.returncode == 1, result.stderr
    logs = {decode(m).message: m.log_time for m in read_mcap(out / "run.mcap").on("/flie/log")}
    limit = logs["mission time limit 8 s reached"]
    assert 7.9e9 <= limit <= 8.1e9
    landed = logs["landed"]
    assert landed > limit and logs["outcome: timeout"] >= landed


def test_a_killed_run_leaves_an_mcap_readable_up_to_its_last_chunk(tmp_path, mission):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "flie_bt", "run", str(mission), "--out", str(out), "--realtime", "--no-plots"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # until 3 s of mission are in telemetry (a chunk is flushed a second)
        tel_path = out / "telemetry.csv"
        if tel_path.exists() and len(tel_path.read_text().splitlines()) > 60:
            break
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    with pytest.raises(Exception):  # noqa: B017 - no summary: the indexed reader refuses it
        read_mcap(out / "run.mcap")
    rec = read_stream(out / "run.mcap")
    rows = rec.on("/flie/telemetry")
    tel = read_telemetry(out / "telemetry.csv")
    assert 20 <= len(rows) <= len(tel)
    assert [r.json()["t"] for r in rows] == list(tel["t"][: len(rows)])  # the same steps, in order
    assert {"/tf", "/flie/log", "/flie/tree"} <= set(rec.topics())


def test_report_rebuilds_run_mcap_for_a_run_without_one(tmp_path, run_dir, recording):
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    (old / "run.mcap").unlink()  # a run made before runs recorded one
    result = flie_bt("report", str(old), "--no-plots")
    assert result.returncode == 0, result.stderr
    assert "run.mcap rebuilt from the recorded files" in result.stdout
    rebuilt = read_mcap(old / "run.mcap")
    assert set(rebuilt.topics()) == set(TOPICS) - CAMERA_TOPICS
    for topic in set(TOPICS) - CAMERA_TOPICS - {"/tf", "/flie/targets", "/flie/log"}:
        assert len(rebuilt.on(topic)) == len(recording.on(topic)), topic
    assert [m.data for m in rebuilt.on("/flie/telemetry")] == [
        m.data for m in recording.on("/flie/telemetry")
    ]
    assert len(rebuilt.on("/tf")) == len(read_telemetry(old / "telemetry.csv"))
    again = flie_bt("report", str(old), "--no-plots")
    assert again.returncode == 0 and "exists, kept" in again.stdout


def test_the_shipped_layout_is_the_built_one_and_names_recorded_topics():
    assert LAYOUT_FILE.read_text(encoding="utf-8") == layout_json()
    text = LAYOUT_FILE.read_text(encoding="utf-8")
    named = {t for t in TOPICS if f'"{t}' in text}
    assert {"/flie/cloud", "/flie/path", "/flie/camera/rgb", "/flie/camera/depth", "/flie/scene"} <= named
    assert {"/flie/standoff", "/flie/log", "/flie/view_poses", "/flie/targets"} <= named


class _Broken:
    """A subscriber that fails on its first message (a full disk)."""

    def __init__(self) -> None:
        self.started = False

    def on_start(self, event):
        self.started = True

    def on_message(self, event):
        raise OSError("No space left on device")


class _Counting:
    def __init__(self) -> None:
        self.messages: list[str] = []

    def on_start(self, event):
        pass

    def on_message(self, event):
        self.messages.append(event.text)


def test_a_failing_subscriber_is_dropped_and_the_others_go_on(tmp_path):
    broken, counting = _Broken(), _Counting()
    hub = MissionEvents([broken, counting])
    hub.start(RunStart(0.0, tmp_path))
    hub.message(Message(1.0, "one"))
    hub.message(Message(2.0, "two"))
    assert broken.started and counting.messages == ["one", "two"]
    assert hub.subscribers == [counting]
    assert hub.errors == ["_Broken stopped at a message event: OSError: No space left on device"]


def test_no_mcap_writes_none_and_refuses_live(tmp_path, mission):
    out = tmp_path / "plain"
    result = flie_bt("run", str(mission), "--out", str(out), "--display", "none", "--no-plots", "--no-mcap")
    assert result.returncode == 0, result.stderr
    assert (out / "summary.json").exists() and not (out / "run.mcap").exists()
    refused = flie_bt("run", str(mission), "--out", str(tmp_path / "x"), "--no-mcap", "--live", "0")
    assert refused.returncode == 2 and "cannot go with --no-mcap" in refused.stderr
