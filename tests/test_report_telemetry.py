"""Telemetry CSV: round trip, fixed columns, and a killed writer's file still parses."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flie_bt.report.telemetry import COLUMNS, HEADER, TelemetryWriter, format_row, read_telemetry


def _row(i: int) -> dict:
    return {
        "t": 0.05 * i,
        "cmd_x": 1.0 + i / 3.0,
        "x": 1.0 + i / 7.0,
        "yaw": -math.pi / 3,
        "dist_poi": math.nan if i % 5 == 0 else 1.0 + 1e-3 * i,
        "similarity": 0.1 * (i % 10),
        "revisit": int(i == 7),
        "behaviour": "Inspect",
        "nmpc_status": "Solve_Succeeded",
        "nmpc_ok": 1,
        "nmpc_solve_ms": 3.25,
        "fault": "drift;dropout" if i == 3 else "",
    }


def test_round_trip_is_exact(tmp_path):
    path = tmp_path / "telemetry.csv"
    with TelemetryWriter(path) as w:
        for i in range(20):
            w.write(**_row(i))
    tel = read_telemetry(path)
    assert not tel.torn and len(tel) == 20
    assert list(tel.columns) == list(COLUMNS)
    assert tel["cmd_x"][4] == 1.0 + 4 / 3.0  # repr round-trips floats exactly
    assert math.isnan(tel["dist_poi"][0]) and tel["dist_poi"][1] == 1.001
    assert math.isnan(tel["cmd_y"][0])  # never written: NaN
    assert tel["revisit"].tolist() == [int(i == 7) for i in range(20)]
    assert tel["fault"][3] == "drift;dropout" and tel["behaviour"][0] == "Inspect"
    assert tel.position().shape == (20, 3)


def test_true_position_is_the_truth_where_recorded_else_the_estimate(tmp_path):
    path = tmp_path / "t.csv"
    with TelemetryWriter(path) as w:
        w.write(t=0.0, x=1.0, y=2.0, z=3.0, true_x=0.9, true_y=2.0, true_z=3.0)
        w.write(t=0.05, x=1.5, y=2.0, z=3.0)  # a real vehicle: no truth
    tel = read_telemetry(path)
    assert tel.true_position().tolist() == [[0.9, 2.0, 3.0], [1.5, 2.0, 3.0]]
    old = tmp_path / "old.csv"  # a run recorded before the true_* columns existed
    old.write_text("t,x,y,z\n0.0,1.0,2.0,3.0\n")
    assert read_telemetry(old).true_position().tolist() == [[1.0, 2.0, 3.0]]


def test_missing_nmpc_ok_reads_as_no_solve(tmp_path):
    path = tmp_path / "t.csv"
    with TelemetryWriter(path) as w:
        w.write(t=0.0)
    assert read_telemetry(path)["nmpc_ok"].tolist() == [-1]


def test_unknown_column_and_separators_in_text(tmp_path):
    with pytest.raises(KeyError, match="unknown telemetry column"):
        format_row({"tt": 1.0})
    line = format_row({"behaviour": "a,b\nc"})
    assert line.count(",") == len(COLUMNS) - 1 and line.endswith("\n") and line.count("\n") == 1


def test_truncated_mid_row_parses_up_to_last_full_row(tmp_path):
    path = tmp_path / "telemetry.csv"
    with TelemetryWriter(path) as w:
        for i in range(10):
            w.write(**_row(i))
    data = path.read_bytes()
    lines = data.split(b"\n")
    full = len(b"\n".join(lines[:9])) + 1  # header + 8 rows, with the newline
    for cut in (full, full + 1, full + len(lines[9]) // 2, len(data) - 1):
        path.write_bytes(data[:cut])
        tel = read_telemetry(path)
        assert len(tel) == 8 + (cut == len(data) - 1)
        assert tel.torn == (cut != full)
        assert tel["t"][-1] == pytest.approx(0.05 * (len(tel) - 1))


def test_header_only_empty_and_corruption(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "\n")
    assert len(read_telemetry(path)) == 0 and not read_telemetry(path).torn
    for text in ("", HEADER[:20]):  # killed before (or while) the header was written
        path.write_text(text)
        tel = read_telemetry(path)
        assert len(tel) == 0 and tel.torn
    path.write_text(HEADER + "\n1,2\n" + format_row({"t": 1.0}))
    with pytest.raises(ValueError, match=":2:"):
        read_telemetry(path)


_CHILD = """
import sys, itertools
from flie_bt.report.telemetry import TelemetryWriter
w = TelemetryWriter(sys.argv[1])
for i in itertools.count():
    w.write(t=i * 0.05, x=float(i), behaviour="Inspect" * 20, fault="x" * 200)
    if i == 50:
        print("ready", flush=True)
"""


def test_sigkilled_writer_leaves_a_valid_file(tmp_path):
    path = tmp_path / "telemetry.csv"
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE, env={**os.environ}
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"ready"
        time.sleep(0.05)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    tel = read_telemetry(path)
    assert len(tel) > 50
    np.testing.assert_array_equal(tel["x"], np.arange(len(tel), dtype=float))
    assert all(b == "Inspect" * 20 for b in tel["behaviour"])
