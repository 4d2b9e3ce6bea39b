"""`flie-bt run` leaves a run directory, `flie-bt report` rebuilds it; kills and reruns lose nothing.

Subprocesses, as a user runs the command, on a whole FLIE mission on the scripted backend (~2 s).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flie_bt.report.ply import read_ply
from flie_bt.report.summary import SUMMARY_KEYS, read_cloud_frames, read_run_info
from flie_bt.report.telemetry import read_telemetry

ROOT = Path(__file__).parent.parent

#: Every key issue 5 asks summary.json for.
ISSUE_KEYS = (
    "outcome",
    "sim_time_s",
    "wall_time_s",
    "structures_inspected",
    "structures_total",
    "loops",
    "view_poses",
    "standoff_error_mean_m",
    "standoff_error_max_m",
    "min_clearance_m",
    "coverage",
    "volume_m3",
    "volume_truth_m3",
    "path_length_m",
    "collisions",
    "nmpc_solve_ms_median",
    "nmpc_failures",
)
PLOTS = ("similarity", "path_3d", "standoff", "yaw", "topdown", "shape")

FLIE = (Path(__file__).parent / "data" / "scripted_flie.yaml").read_text(encoding="utf-8")


def _env() -> dict[str, str]:
    return dict(os.environ, PY_TREES_DISABLE_COLORS="1")


def flie_bt(*args: str, cwd: Path = ROOT, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flie_bt", *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "flie.yaml"
    path.write_text(FLIE)
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, mission) -> Path:
    out = tmp_path_factory.mktemp("runs") / "run"
    result = flie_bt("run", str(mission), "--out", str(out), "--display", "none")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith(f"run directory {out}")
    return out


def test_a_run_writes_every_file_and_they_parse(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())  # strict JSON
    assert all(key in summary for key in ISSUE_KEYS)
    assert list(summary)[: len(SUMMARY_KEYS)] == list(SUMMARY_KEYS)
    assert summary["outcome"] == "complete" and summary["loops"] == 2 and summary["coverage"] > 0.9
    tel = read_telemetry(run_dir / "telemetry.csv")
    assert not tel.torn and len(tel) == summary["telemetry_rows"] > 500
    log = (run_dir / "tree.log").read_text()
    assert log.count("--- t=") >= 5 and "Inspect [*]" in log and "| SUCCESS | Land" in log
    cloud = read_ply(run_dir / "cloud.ply")
    assert len(cloud.vertices) == summary["cloud_points"] > 1000
    shape = read_ply(run_dir / "shape.ply")
    assert shape.faces is not None and len(shape.faces) == summary["shape_faces"] > 0
    assert (run_dir / "shape.stl").stat().st_size > 84
    for name in PLOTS:
        assert (run_dir / "plots" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    info = read_run_info(run_dir)
    assert info["outcome"] == "complete" and info["backend"] == "scripted"
    assert not (run_dir / "cloud_frames.f32").exists()  # merged into cloud.ply


def test_report_rebuilds_the_same_summary_determinism_and_prints_a_table(run_dir, tmp_path):
    """Determinism (the run's finish calls the same rebuilder) and the table `report` prints."""
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    for derived in ("summary.json", "shape.ply", "shape.stl"):
        (copy / derived).unlink()
    shutil.rmtree(copy / "plots")
    result = flie_bt("report", str(copy))
    assert result.returncode == 0, result.stderr
    assert json.loads((copy / "summary.json").read_text()) == json.loads(
        (run_dir / "summary.json").read_text()
    )
    assert (copy / "shape.ply").read_bytes() == (run_dir / "shape.ply").read_bytes()
    assert sorted(p.name for p in (copy / "plots").iterdir()) == sorted(f"{n}.png" for n in PLOTS)
    lines = result.stdout.splitlines()
    assert any(line.split() == ["outcome", "complete"] for line in lines)
    assert any(line.startswith("coverage_per_structure[box0]") for line in lines)


@pytest.mark.parametrize("bad", ["missing", "empty", "file", "no_run_json", "bad_run_json", "bad_row"])
def test_report_of_something_that_is_not_a_run_directory_exits_2(tmp_path, bad):
    target = tmp_path / "x"
    if bad == "empty":
        target.mkdir()
    elif bad == "file":
        target.write_text("hello")
    elif bad != "missing":
        target.mkdir()
        (target / "telemetry.csv").write_text("t,x\n1,2\n3\n4,5\n" if bad == "bad_row" else "t,x\n1,2\n")
        if bad != "no_run_json":
            (target / "run.json").write_text("{" if bad == "bad_run_json" else "{}")
    result = flie_bt("report", str(target))
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and str(target) in result.stderr
    assert "Traceback" not in result.stderr


def test_a_rerun_never_overwrites_a_run_directory(run_dir, mission):
    before = {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()}
    result = flie_bt("run", str(mission), "--out", str(run_dir), "--display", "none")
    assert result.returncode == 2
    assert f"run directory {run_dir} exists and is not empty" in result.stderr
    assert {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()} == before


def test_default_run_directories_are_timestamped_and_distinct(tmp_path, mission):
    for _ in range(2):
        result = flie_bt(
            "run", str(mission), "--display", "none", "--no-plots", "--max-time", "1", cwd=tmp_path
        )
        assert result.returncode == 1, result.stderr  # the time limit: not complete
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(r.name[:8].isdigit() and "FlieMission" in r.name for r in runs)
    for r in runs:
        assert json.loads((r / "summary.json").read_text())["outcome"] == "timeout"


def _start_realtime(mission: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "flie_bt", "run", str(mission), "--out", str(out), "--realtime"],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_frames(proc: subprocess.Popen, out: Path, timeout: float = 60.0) -> None:
    """Until the run has telemetry rows and some cloud frames on disk (it is inspecting)."""
    frames = out / "cloud_frames.f32"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if frames.exists() and frames.stat().st_size > 12 * 1000:
            return
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.1)
    proc.kill()
    pytest.fail("the run recorded no frames in time")


def test_a_killed_run_leaves_files_that_parse_and_report_completes_them(tmp_path, mission):
    out = tmp_path / "killed"
    proc = _start_realtime(mission, out)
    _wait_for_frames(proc, out)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert read_run_info(out)["outcome"] == "running"  # never got its last word
    tel = read_telemetry(out / "telemetry.csv")  # a torn last line is dropped, not an error
    assert len(tel) > 20
    assert len(read_cloud_frames(out / "cloud_frames.f32")) >= 1000
    assert "--- t=" in (out / "tree.log").read_text()
    assert not (out / "summary.json").exists()
    result = flie_bt("report", str(out), "--no-plots")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "incomplete" and summary["telemetry_rows"] == len(tel)
    assert summary["cloud_points"] > 0 and read_ply(out / "cloud.ply").vertices.shape[1] == 3


def test_sigterm_stops_like_ctrl_c_and_saves(tmp_path, mission):
    out = tmp_path / "terminated"
    proc = _start_realtime(mission, out)
    _wait_for_frames(proc, out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "interrupted" in err and "landed" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["cloud_points"] > 0
    assert (out / "cloud.ply").exists() and (out / "shape.ply").exists()
