"""Filled alpha shape: volumes of sampled boxes and L-prisms (as a drone sees them) within 5%."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.report.ply import read_ply
from flie_bt.report.shape import (
    ShapeParams,
    alpha_shape,
    clusters,
    mesh_volume,
    read_stl,
    voxel_downsample,
    write_shape,
)
from flie_bt.report.truth import box_surface, polygon_area, prism_surface

L_FOOTPRINT = [(0, 0), (1.2, 0), (1.2, 0.6), (0.6, 0.6), (0.6, 1.2), (0, 1.2)]
SIDES = ("+x", "-x", "+y", "-y")
NOISE = 0.005  # m, about a D455 at 1 m


def _noisy(points: np.ndarray, seed: int) -> np.ndarray:
    return points + np.random.default_rng(seed).normal(0.0, NOISE, points.shape)


def _box(seed: int, faces=(*SIDES, "+z", "-z"), yaw=0.3) -> np.ndarray:
    return _noisy(box_surface((0.0, 0.0, 0.75), (1.0, 0.8, 1.5), yaw, 0.05, faces)[0], seed)


def _l_prism(seed: int, closed: bool) -> np.ndarray:
    return _noisy(prism_surface(L_FOOTPRINT, 0.0, 1.0, 0.05, top=closed, bottom=closed)[0], seed)


BOX_TRUTH = 1.0 * 0.8 * 1.5
L_TRUTH = polygon_area(L_FOOTPRINT) * 1.0  # 1.08 m³


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize(
    ("name", "make", "truth"),
    [
        ("box closed", lambda s: _box(s), BOX_TRUTH),
        ("box side walls only", lambda s: _box(s, SIDES), BOX_TRUTH),
        ("L closed", lambda s: _l_prism(s, True), L_TRUTH),
        ("L side walls only", lambda s: _l_prism(s, False), L_TRUTH),
    ],
)
def test_volume_within_5_percent(name, make, truth, seed):
    shape = alpha_shape(make(seed))
    assert shape.volume == pytest.approx(truth, rel=0.05), name
    assert shape.n_enclosed > 0  # the interior was filled, not a hollow shell
    # The boundary mesh is closed and outward-oriented: its volume is the solid's.
    assert mesh_volume(shape.vertices, shape.faces) == pytest.approx(shape.volume, rel=1e-9)


def test_flood_fill_alone_fills_a_closed_scan_but_not_an_open_top():
    closed = alpha_shape(_box(0), fill="flood")
    assert closed.volume == pytest.approx(BOX_TRUTH, rel=0.05)
    hollow = alpha_shape(_box(0, SIDES), fill="flood")
    assert hollow.volume < 0.2 * BOX_TRUTH  # the flood enters through the open top: documented


def test_voxel_fill_overshoots_by_its_skin():
    """Counting voxels keeps about half a voxel of skin outside the wall: biased high, as documented."""
    assert BOX_TRUTH < alpha_shape(_box(0), fill="voxel").volume < 1.3 * BOX_TRUTH


def test_ground_extension_restores_the_masked_band():
    """The filter drops z < 0.2 m; with ground_z the walls are extended down to the ground."""
    pts = _box(0, SIDES, yaw=0.0)
    pts = pts[pts[:, 2] > 0.2]
    cut = alpha_shape(pts)
    grounded = alpha_shape(pts, ground_z=0.0)
    assert cut.volume == pytest.approx(BOX_TRUTH * (1.3 / 1.5), rel=0.05)
    assert grounded.volume == pytest.approx(BOX_TRUTH, rel=0.05)


def test_a_gap_wider_than_two_alpha_stays_open():
    """Two boxes 0.3 m apart are two solids, not one bridged block (alpha 0.12 bridges < 0.24 m)."""
    a = box_surface((0.0, 0.0, 0.5), (0.6, 0.6, 1.0), 0.0, 0.05, SIDES)[0]
    b = box_surface((0.9, 0.0, 0.5), (0.6, 0.6, 1.0), 0.0, 0.05, SIDES)[0]
    shape = alpha_shape(_noisy(np.vstack([a, b]), 4))
    assert shape.volume == pytest.approx(2 * 0.36, rel=0.06)


def test_deterministic_and_degenerate_inputs():
    pts = _l_prism(2, False)
    a, b = alpha_shape(pts), alpha_shape(pts)
    assert a.volume == b.volume and np.array_equal(a.faces, b.faces)
    assert alpha_shape(np.zeros((0, 3))).empty
    assert alpha_shape(pts[:3]).volume == 0.0
    flat = np.column_stack([np.random.default_rng(0).random((100, 2)), np.zeros(100)])
    assert alpha_shape(flat, downsample=False, denoise=False).volume == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="fill must be"):
        alpha_shape(pts, fill="magic")


def test_write_ply_and_stl(tmp_path):
    shape = alpha_shape(_box(0))
    ply = read_ply(write_shape(shape, tmp_path / "shape.ply"))
    assert ply.faces is not None and len(ply.faces) == len(shape.faces)
    assert any("volume_m3" in c for c in ply.comments)
    assert mesh_volume(ply.vertices, ply.faces) == pytest.approx(shape.volume, rel=1e-5)
    v, f = read_stl(write_shape(shape, tmp_path / "shape.stl"))
    assert mesh_volume(v, f) == pytest.approx(shape.volume, rel=1e-5)


def test_params_and_downsample():
    assert ShapeParams().alpha == 0.12 and ShapeParams().fill == "hybrid"
    pts = np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [0.3, 0.3, 0.3]])
    np.testing.assert_allclose(voxel_downsample(pts, 0.05), [[0.015, 0.015, 0.015], [0.3, 0.3, 0.3]])


def test_separate_structures_are_shaped_one_by_one():
    a = _noisy(box_surface((0.0, 0.0, 0.5), (0.6, 0.6, 1.0), 0.0, 0.05, SIDES)[0], 5)
    b = _noisy(box_surface((3.0, 1.0, 0.5), (0.6, 0.6, 1.0), 0.4, 0.05, SIDES)[0], 6)
    both = alpha_shape(np.vstack([a, b]))
    assert both.volume == pytest.approx(alpha_shape(a).volume + alpha_shape(b).volume, rel=1e-12)
    assert mesh_volume(both.vertices, both.faces) == pytest.approx(both.volume, rel=1e-9)
    assert len(clusters(np.vstack([a, b]), 0.5)) == 2
    shifted = a + np.array([0.8, 0.0, 0.0])  # 0.2 m apart: one group
    assert len(clusters(np.vstack([a, shifted]), 0.5)) == 1
