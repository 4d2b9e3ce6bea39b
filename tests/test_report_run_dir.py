"""RunDirWriter: the files a run leaves, plain-value inputs, and a SIGKILLed recording process."""

from __future__ import annotations

import datetime as dt
import os
import signal
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from flie_bt.report.ply import read_ply
from flie_bt.report.run_dir import RunDirWriter, default_run_dir
from flie_bt.report.summary import read_run_info, read_summary, rebuild_summary
from flie_bt.report.telemetry import read_telemetry
from flie_bt.report.truth import box_surface, box_truth, load_truth

BOX = box_truth("block", (2.0, 0.0, 0.5), (1.0, 1.0, 1.0))


@dataclass
class State:  # VehicleState-shaped
    position: np.ndarray
    yaw: float
    velocity: np.ndarray


@dataclass
class Ref:  # Reference-shaped
    position: np.ndarray
    yaw: float


@dataclass
class Nmpc:  # NmpcResult-shaped
    ok: bool
    solve_time_s: float
    status: str


def _record(rec: RunDirWriter, n: int = 5) -> None:
    for i in range(n):
        rec.step(
            0.05 * i,
            State(np.array([0.8, 0.1 * i, 0.5]), 0.0, np.array([0.0, 2.0, 0.0])),
            Ref(np.array([1.0, 0.1 * i, 0.5]), 0.1),
            dist_poi=0.7,
            similarity=0.3 if i == 2 else None,
            behaviour="Inspect",
            nmpc=Nmpc(i != 3, 0.002, "ok" if i != 3 else "infeasible"),
            fault=("drift", "dropout") if i == 1 else "",
        )


def test_files_and_values(tmp_path):
    rec = RunDirWriter(tmp_path / "run", truth=[BOX], info={"mission": "m.yaml"})
    assert read_run_info(rec.run_dir)["outcome"] == "running"
    _record(rec)
    seen = box_surface((2.0, 0.0, 0.5), (1.0, 1.0, 1.0), 0.0, 0.05, ("-x",))[0]
    rec.add_cloud(seen)
    rec.add_cloud(np.array([[np.nan, 0, 0]]))  # dropped
    summary = rec.finish("success", plots=False, backend="scripted")
    run = rec.run_dir
    assert {p.name for p in run.iterdir()} == {
        "run.json",
        "truth.npz",
        "telemetry.csv",
        "cloud.ply",
        "shape.ply",
        "shape.stl",
        "summary.json",
    }
    tel = read_telemetry(run / "telemetry.csv")
    assert tel["cmd_yaw"][0] == 0.1 and tel["vy"][0] == 2.0 and tel["nmpc_ok"].tolist() == [1, 1, 1, 0, 1]
    assert tel["nmpc_status"][3] == "infeasible" and tel["fault"][1] == "drift;dropout"
    assert tel["nmpc_solve_ms"][0] == pytest.approx(2.0)
    assert len(read_ply(run / "cloud.ply").vertices) == len(seen)  # merged at 2 cm: all distinct
    assert load_truth(run / "truth.npz")[0].volume == 1.0
    info = read_run_info(run)
    assert info["outcome"] == "success" and info["backend"] == "scripted" and info["mission"] == "m.yaml"
    assert summary == read_summary(run / "summary.json") == rebuild_summary(run, write=False, plots=False)
    # One face of four, plus the two 0.1 m strips (2 of 20 sample columns) of each neighbouring face.
    assert summary["coverage"] == pytest.approx((1 + 2 * 2 / 20) / 4) and summary["nmpc_failures"] == 1
    assert summary["standoff_error_mean_m"] == pytest.approx(0.3)
    assert rec.finish("other") is summary  # idempotent
    with pytest.raises(ValueError):
        rec.add_cloud(seen)


def test_backend_counters_override(tmp_path):
    """A tick can hold several NMPC solves: the backend's own counter and median win when given."""
    rec = RunDirWriter(tmp_path / "c")
    for i in range(3):
        rec.step(0.05 * i, nmpc=Nmpc(True, 0.01, "ok"), nmpc_solve_ms=4.0, nmpc_fail_count=2 * i)
    s = rec.finish("complete", plots=False)
    assert s["nmpc_failures"] == 4 and s["nmpc_solve_ms_median"] == 4.0


def test_context_manager_marks_errors(tmp_path):
    with pytest.raises(RuntimeError), RunDirWriter(tmp_path / "r") as rec:
        _record(rec, 2)
        raise RuntimeError("backend died")
    assert read_run_info(tmp_path / "r")["outcome"] == "error"
    assert read_summary(tmp_path / "r" / "summary.json")["telemetry_rows"] == 2


def test_default_run_dir():
    when = dt.datetime(2026, 12, 14, 4, 5, 6, tzinfo=dt.timezone.utc)
    assert default_run_dir("single structure.yaml", "runs", when).as_posix() == (
        "runs/20261214-040506-single_structure.yaml"
    )


_CHILD = """
import sys, itertools
import numpy as np
from flie_bt.report.run_dir import RunDirWriter
from flie_bt.report.truth import box_truth
rec = RunDirWriter(sys.argv[1], truth=[box_truth("b", (2, 0, 0.5), (1, 1, 1))])
rng = np.random.default_rng(0)
for i in itertools.count():
    rec.step(0.05 * i, behaviour="Inspect", dist_poi=1.0)
    rec.add_cloud(rng.random((50, 3)) + [1.5, -0.5, 0.0])
    if i == 100:
        print("ready", flush=True)
"""


def test_sigkilled_recording_can_be_reported(tmp_path):
    run = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(run)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"ready"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    s = rebuild_summary(run, plots=False)
    assert s["outcome"] == "incomplete" and s["telemetry_rows"] > 100 and s["cloud_points"] > 1000
