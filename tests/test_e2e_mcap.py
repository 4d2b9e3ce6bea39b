"""End to end in PyBullet: `flie-bt run missions/single_structure.yaml` leaves a run.mcap with the D455's
frames (848x480 depth and RGB), the camera mounted on the body, P_c, and the faults as log lines.

One short flight (the shipped mission and world, a wind gust added, a 25 s limit: take-off and the
E2 turn that finds the structure), as a user runs it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap_read import decode, read_mcap

from flie_bt.report.telemetry import read_telemetry

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_structure.yaml"
WORLD = ROOT / "missions" / "worlds" / "single_structure.yaml"


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("pybullet")
    text = MISSION.read_text(encoding="utf-8").replace("worlds/single_structure.yaml", str(WORLD))
    mission = base / "single_structure.yaml"
    gust = "\nfaults:\n  wind_gust: {start: 6.0, duration: 1.0, force: [0.3, 0.0, 0.0]}\n"
    mission.write_text(text + gust, encoding="utf-8")
    out = base / "run"
    result = subprocess.run(
        [sys.executable, "-m", "flie_bt", "run", str(mission), "--out", str(out), "--display", "none",
         "--no-plots", "--max-time", "25"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 1, result.stderr  # the time limit: a mission not finished
    return out


def test_the_d455_frames_are_recorded_with_the_camera_on_the_body(flown):
    rec = read_mcap(flown / "run.mcap")
    rgb, frames = rec.on("/flie/camera/rgb"), len(rec.on("/flie/camera/depth"))
    assert len(rgb) >= 2 and frames > len(rgb)  # RGB only where rendered: the first loop's first frames
    image = cv2.imdecode(np.frombuffer(decode(rgb[-1]).data, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (480, 848, 3) and image.std() > 5  # a rendered scene, not a blank
    depth = decode(rec.on("/flie/camera/depth")[-1])
    mm = np.frombuffer(depth.data, "<u2").reshape(480, 848)
    assert (depth.width, depth.height, depth.encoding) == (848, 480, "16UC1") and (mm > 0).mean() > 0.3
    mounts = [decode(m) for m in rec.on("/tf") if decode(m).child_frame_id == "camera"]
    assert len(mounts) == frames
    offsets = np.array([[t.translation.x, t.translation.y, t.translation.z] for t in mounts])
    assert np.ptp(offsets, axis=0).max() < 1e-6  # a fixed mount: base -> camera does not change
    q = mounts[0].rotation  # optical z (forward) along body x: the camera looks ahead
    z_axis = np.array([2 * (q.x * q.z + q.w * q.y), 2 * (q.y * q.z - q.w * q.x), 1 - 2 * (q.x**2 + q.y**2)])
    assert z_axis[0] > 0.9
    cubes = decode(rec.on("/flie/structures")[0]).entities[0].cubes  # the world's blocks, ground truth
    assert len(cubes) >= 1 and all(c.size.z > 0.1 for c in cubes)
    calibration = decode(rec.on("/flie/camera/calibration")[0])
    assert calibration.K[0] == pytest.approx(848 / 2 / np.tan(np.radians(43.0)), rel=1e-6)


def test_faults_and_the_time_limit_are_logged_and_poses_follow_telemetry(flown):
    rec = read_mcap(flown / "run.mcap")
    logs = {decode(m).message: m.log_time for m in rec.on("/flie/log")}
    assert logs["fault wind_gust start"] == pytest.approx(6.0e9, abs=0.1e9)
    assert logs["fault wind_gust end"] == pytest.approx(7.0e9, abs=0.1e9)
    assert "mission time limit 25 s reached" in logs and "outcome: timeout" in logs
    tel = read_telemetry(flown / "telemetry.csv")
    bodies = [decode(m) for m in rec.on("/tf") if decode(m).child_frame_id == "base"]
    assert len(bodies) == len(tel) == len(rec.on("/flie/telemetry"))
    last = bodies[-1].translation
    assert (last.x, last.y, last.z) == pytest.approx((tel["x"][-1], tel["y"][-1], tel["z"][-1]), abs=1e-12)
