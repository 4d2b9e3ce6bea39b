"""Plots: every figure is a non-empty PNG, with data and without, and the bytes are deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.report.plots import (
    PLOT_FILES,
    make_plots,
    plot_shape,
    plot_similarity,
    plot_standoff,
    plot_topdown,
    plot_yaw,
)
from flie_bt.report.shape import alpha_shape
from flie_bt.report.telemetry import TelemetryWriter, read_telemetry
from flie_bt.report.truth import box_surface, box_truth

PNG = b"\x89PNG\r\n\x1a\n"
BOX = box_truth("block", (2.0, 0.0, 0.75), (1.2, 1.2, 1.5), yaw=0.2)


@pytest.fixture(scope="module")
def telemetry(tmp_path_factory):
    path = tmp_path_factory.mktemp("tel") / "telemetry.csv"
    rng = np.random.default_rng(0)
    with TelemetryWriter(path) as w:
        for i in range(400):
            a = 2 * np.pi * i / 200
            w.write(
                t=0.05 * i,
                cmd_x=2 + 1.6 * np.cos(a),
                cmd_y=1.6 * np.sin(a),
                cmd_z=0.6 + 0.5 * (i >= 200),
                cmd_yaw=np.arctan2(np.sin(a + np.pi), np.cos(a + np.pi)),
                x=2 + 1.6 * np.cos(a - 0.03),
                y=1.6 * np.sin(a - 0.03),
                z=0.6 + 0.5 * (i >= 205),
                yaw=np.arctan2(np.sin(a + np.pi - 0.03), np.cos(a + np.pi - 0.03)),
                dist_poi=1.0 + 0.02 * rng.standard_normal(),
                similarity=0.3 + 0.05 * rng.standard_normal() if i % 10 == 0 else None,
                threshold=0.6 if i < 60 else 0.31,
                revisit=int(i == 190),
                behaviour="Inspect" if i > 20 else "GoTo",
            )
    return read_telemetry(path)


def _is_png(path, min_bytes=5000):
    data = path.read_bytes()
    return data[:8] == PNG and len(data) > min_bytes


def test_all_figures(telemetry, tmp_path):
    cloud = box_surface((2.0, 0.0, 0.75), (1.2, 1.2, 1.5), 0.2, 0.05, ("+x", "-x", "+y", "-y"))[0]
    shape = alpha_shape(cloud, ground_z=0.0)
    paths = make_plots(telemetry, tmp_path / "plots", [BOX], cloud, shape=shape)
    assert [p.name for p in paths] == list(PLOT_FILES)
    assert all(_is_png(p) for p in paths)


def test_deterministic_bytes(telemetry, tmp_path):
    a = plot_similarity(telemetry, tmp_path / "a.png").read_bytes()
    b = plot_similarity(telemetry, tmp_path / "b.png").read_bytes()
    assert a == b


def test_no_data_figures(tmp_path):
    path = tmp_path / "empty.csv"
    with TelemetryWriter(path) as w:
        w.write(t=0.0, x=0.0, y=0.0, z=0.0, yaw=0.0)
    tel = read_telemetry(path)
    for p in (
        plot_similarity(tel, tmp_path / "s.png"),
        plot_standoff(tel, tmp_path / "d.png"),
        plot_yaw(tel, tmp_path / "y.png"),
        plot_topdown(tel, tmp_path / "t.png"),
        plot_shape(np.zeros((0, 3)), np.zeros((0, 3), int), tmp_path / "e.png", 0.0),
    ):
        assert _is_png(p, 2000)
    assert len(make_plots(tel, tmp_path / "plots")) == len(PLOT_FILES) - 1  # no shape given
