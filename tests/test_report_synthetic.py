"""The synthetic recorded run: deterministic, and the loop it flies keeps the standoff."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.report.summary import read_summary
from flie_bt.report.synthetic import _loop_point, synthetic_run, synthetic_structure, visible_points
from flie_bt.report.telemetry import read_telemetry


def test_loop_keeps_the_standoff_and_faces_the_box():
    half = np.array([0.6, 0.6])
    for s in np.linspace(0.0, 20.0, 57):
        p, yaw = _loop_point(float(s), half, 1.0)
        nearest = np.clip(p, -half, half)
        assert np.linalg.norm(p - nearest) == pytest.approx(1.0)
        to_box = nearest - p
        assert math.atan2(to_box[1], to_box[0]) == pytest.approx(yaw, abs=1e-9)


def test_camera_sees_only_the_facing_side():
    box = synthetic_structure()
    pts = visible_points(
        box.surface_points, box.surface_normals, np.array([4.6, 0.0, 0.8]), math.pi, np.random.default_rng(0)
    )
    assert len(pts) > 100 and np.allclose(pts[:, 0], 3.6, atol=0.03) and pts[:, 2].min() > 0.2


def test_deterministic(tmp_path):
    a = synthetic_run(tmp_path / "a", seed=3, plots=False, levels=(0.8,)).summary
    b = synthetic_run(tmp_path / "b", seed=3, plots=False, levels=(0.8,)).summary
    for s in (a, b):
        s.pop("wall_time_s")
    assert a == b
    tel = read_telemetry(tmp_path / "a" / "telemetry.csv")
    assert (tel["behaviour"][0], tel["loop"].max()) == ("Inspect", 1)
    assert read_summary(tmp_path / "a" / "summary.json")["loops"] == 1
