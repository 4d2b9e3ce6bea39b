"""summary.json: its numbers against hand-worked values; rebuilt from the files it is the one written (a
determinism check: the recorder's finish calls the rebuilder); a killed run still gets one."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from flie_bt.report.shape import ShapeParams
from flie_bt.report.summary import (
    CLOUD,
    CLOUD_FRAMES,
    PLOTS,
    SHAPE_PLY,
    SHAPE_STL,
    SUMMARY,
    SUMMARY_KEYS,
    TELEMETRY,
    ReportParams,
    compute_summary,
    format_summary,
    read_run_info,
    read_summary,
    rebuild_summary,
)
from flie_bt.report.synthetic import synthetic_run
from flie_bt.report.telemetry import TelemetryWriter, read_telemetry
from flie_bt.report.truth import StructureTruth


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    synthetic_run(run, seed=1, plots=False)
    return run


def _side_faces_of_the_unit_cube() -> StructureTruth:
    """A 2 x 2 x 2 m box on the ground centred at (0, 0, 1), sampled by hand: its four side faces on a
    0.1 m grid at cell centres (20 x 20 samples each, equal areas), no top."""
    c = np.arange(-0.95, 1.0, 0.1)  # 20 cell centres across a face
    z = c + 1.0
    a, h = (g.ravel() for g in np.meshgrid(c, z))
    one = np.ones_like(a)
    faces = [  # (points, outward normal)
        (np.c_[one, a, h], (1, 0, 0)),
        (np.c_[-one, a, h], (-1, 0, 0)),
        (np.c_[a, one, h], (0, 1, 0)),
        (np.c_[a, -one, h], (0, -1, 0)),
    ]
    points = np.vstack([f for f, _ in faces])
    normals = np.vstack([np.tile(n, (len(f), 1)) for f, n in faces]).astype(float)
    return StructureTruth("cube", points, normals, 8.0, boxes=np.array([[0.0, 0.0, 1.0, 2, 2, 2, 0.0]]))


def test_summary_of_known_telemetry_gives_the_hand_worked_numbers(tmp_path):
    """41 rows, 2 s: the vehicle passes the +x face 1 m out, dipping to 0.6 m of it at t = 1 s."""
    path = tmp_path / TELEMETRY
    with TelemetryWriter(path) as w:
        for i in range(41):
            x = 1.6 if i == 20 else 2.0
            y = -1.0 + 0.05 * i
            w.write(
                t=10.0 + 0.05 * i,
                x=x,
                y=y,
                z=1.0,
                cmd_x=x,
                cmd_y=y,
                cmd_z=1.0,
                true_x=x,
                true_y=y,
                true_z=1.0,
                dist_poi={10: 1.1, 30: 0.95}.get(i, 1.0) if i < 40 else None,
                behaviour="Inspect" if i < 40 else "Land",
                loop=1 if i < 20 else 2,
                view_pose=i // 4,
                nmpc_ok=0 if i in (3, 4) else 1,
                nmpc_solve_ms=0.1 * i,
                collision=1 if i in (5, 6, 7, 25) else 0,
            )
    cube = _side_faces_of_the_unit_cube()
    # The cloud saw the +x and -x faces exactly (at z >= 0.2, above the filter's ground mask).
    seen = cube.surface_points[np.abs(cube.surface_normals[:, 0]) > 0.5]
    s = compute_summary(read_telemetry(path), seen, [cube], info={"outcome": "complete"})
    assert s["outcome"] == "complete"
    assert s["sim_time_s"] == pytest.approx(2.0)
    assert s["path_length_m"] == pytest.approx(2.0 - 0.1 + 2 * np.hypot(0.4, 0.05))  # the dip's detour
    assert s["min_clearance_m"] == pytest.approx(0.6)
    assert s["standoff_error_mean_m"] == pytest.approx((0.1 + 0.05) / 40)  # 40 Inspect rows
    assert s["standoff_error_max_m"] == pytest.approx(0.1)
    assert s["loops"] == 2 and s["view_poses"] == 10
    assert s["collisions"] == 2  # rows 5-7 are one contact, row 25 another
    assert s["nmpc_failures"] == 2 and s["nmpc_solve_ms_median"] == pytest.approx(2.0)
    # Samples at z >= 0.2 (18 of 20 rows): the x faces, plus the y faces' outer columns (0.07 m from
    # the x faces' edge samples); the next columns in are 0.16 m away. (2·20 + 2·2) / 80 columns.
    assert s["coverage"] == pytest.approx(44 / 80)
    assert s["structures_total"] == 1 and s["structures_inspected"] == 1  # 0.55 >= 0.5
    assert s["volume_truth_m3"] == pytest.approx(8.0)


def test_summary_has_every_key_and_sensible_values(finished_run):
    s = read_summary(finished_run / SUMMARY)
    assert list(s)[: len(SUMMARY_KEYS)] == list(SUMMARY_KEYS)
    assert s["outcome"] == "success" and s["structures_total"] == 1 and s["structures_inspected"] == 1
    assert s["loops"] == 2 and s["view_poses"] > 50
    assert s["coverage"] >= 0.9 and s["coverage_per_structure"]["block"] == s["coverage"]
    assert s["volume_m3"] == pytest.approx(s["volume_truth_m3"], rel=0.05)  # the alpha shape of its cloud
    assert s["standoff_error_mean_m"] < 0.03 and s["min_clearance_m"] > 0.9
    assert s["nmpc_failures"] > 0 and s["nmpc_solve_ms_median"] > 0
    assert s["collisions"] == 0 and s["path_length_m"] > 20 and s["sim_time_s"] > 40
    assert s["wall_time_s"] >= 0 and not s["telemetry_torn"]


def test_rebuilt_summary_equals_written_determinism(finished_run, tmp_path):
    """Determinism: the summary rebuilt from the files is byte for byte the one written."""
    run = tmp_path / "copy"
    shutil.copytree(finished_run, run)
    written = (run / SUMMARY).read_text()
    for name in (SUMMARY, SHAPE_PLY, SHAPE_STL):
        (run / name).unlink()
    rebuilt = rebuild_summary(run, plots=False)
    assert rebuilt == json.loads(written)
    assert (run / SUMMARY).read_text() == written  # byte for byte
    assert (run / SHAPE_PLY).exists() and (run / SHAPE_STL).exists()
    assert "NaN" not in written  # strict JSON


def test_killed_run_is_completed_from_its_files(tmp_path):
    """No finish(): run.json still says "running", no cloud.ply; the telemetry is torn mid-row."""
    run = tmp_path / "killed"
    rec = synthetic_run(run, seed=2, finish=False, steps=300)
    rec._telemetry.close()  # what the kernel would have: everything flushed so far
    rec._frames.close()
    data = (run / TELEMETRY).read_bytes()
    (run / TELEMETRY).write_bytes(data[: len(data) - 40])  # cut the last row in two
    assert read_run_info(run)["outcome"] == "running" and not (run / CLOUD).exists()
    s = rebuild_summary(run, plots=True)
    assert s["outcome"] == "incomplete" and s["telemetry_torn"] and s["telemetry_rows"] == 299
    assert (run / CLOUD).exists() and (run / CLOUD_FRAMES).exists()
    assert s["cloud_points"] > 0 and s["wall_time_s"] is not None
    assert 0.2 < s["coverage"] < 0.9  # a third of one loop
    assert sorted(p.name for p in (run / PLOTS).iterdir())[0] == "path_3d.png"
    assert rebuild_summary(run, plots=False) == s  # and again: deterministic


def test_params_round_trip_and_table():
    p = ReportParams(desired_standoff=1.5, shape=ShapeParams(alpha=0.2, ground_z=None))
    q = ReportParams.from_dict(json.loads(json.dumps(p.to_dict())))
    assert q == p
    assert ReportParams.from_dict({"unknown_future_key": 1}) == ReportParams()
    table = format_summary({"outcome": "success", "coverage": 0.91234, "per": {"a": 1.0}, "x": None})
    assert table.splitlines() == ["outcome   success", "coverage  0.9123", "per[a]    1", "x         -"]


def test_counter_fallbacks_and_empty_inputs(tmp_path):
    path = tmp_path / "t.csv"
    with TelemetryWriter(path) as w:
        for i in range(6):
            w.write(
                t=0.1 * i,
                x=0.0,
                y=0.0,
                z=1.0,
                cmd_x=float(i // 2),
                cmd_y=0.0,
                cmd_z=1.0,
                behaviour="Inspect",
                dist_poi=1.1,
                revisit=int(i == 3),
            )
    tel = read_telemetry(path)
    s = compute_summary(tel, np.zeros((0, 3)), [])
    assert s["loops"] == 2 and s["view_poses"] == 3  # revisits + 1; distinct references
    assert s["standoff_error_max_m"] == pytest.approx(0.1)
    assert s["standoff_error_settled_max_m"] == pytest.approx(0.1)  # rows 0 and 1 sit on their reference
    assert s["volume_m3"] == 0.0 and s["volume_truth_m3"] is None and s["coverage"] is None
    assert s["outcome"] == "incomplete" and s["min_clearance_m"] is None
