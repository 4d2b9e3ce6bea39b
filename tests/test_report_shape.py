"""Filled alpha shape: volumes of sampled boxes and L-prisms (as a drone sees them) within 5%."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.report.ply import read_ply
from flie_bt.report.shape import (
    ShapeParams,
    alpha_shape,
    clusters,
    enclosed_in_slices,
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


def _cells_surface(cells: list[tuple[float, float, float]], edge: float) -> np.ndarray:
    """Samples on the exposed faces of a union of cubes (centres ``cells``): shared faces dropped."""
    out = []
    for i, c in enumerate(cells):
        p = box_surface(c, (edge, edge, edge), 0.0, 0.05)[0]
        keep = np.ones(len(p), dtype=bool)
        for j, other in enumerate(cells):
            if j != i:
                keep &= ~np.all(np.abs(p - np.array(other)) <= edge / 2 + 1e-9, axis=1)
        out.append(p[keep])
    return np.vstack(out)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("yaw", [0.0, 0.3])
def test_the_closing_skin_does_not_fill_concave_corners(seed, yaw):
    """A 1.2 m cube of eight 0.6 m cells with one top corner cell missing (a notch where three concave
    faces meet, like the mock-up's step), every exposed face sampled: 7 × 0.216 m³; and the closed L.
    The closing grows each surface outward by a voxel; while the fill test accepted tetrahedra whose
    centroids lay in that skin, those spanning the notch and the L's inner edge passed: +2.3 % and
    +1.9 % (the mock-up flown: +6.4 %). Without the skin both read within 1 %."""
    cells = [(x, y, z) for x in (0.3, 0.9) for y in (0.3, 0.9) for z in (0.3, 0.9)][:-1]
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    notched = _noisy(_cells_surface(cells, 0.6), seed) @ turn.T
    assert alpha_shape(notched).volume == pytest.approx(7 * 0.6**3, rel=0.012)
    assert alpha_shape(_l_prism(seed, True) @ turn.T).volume == pytest.approx(L_TRUTH, rel=0.012)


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


def _without_strip(points: np.ndarray, corner: tuple[float, float], width: float) -> np.ndarray:
    """``points`` without a vertical strip ``width`` wide centred on the edge at ``corner`` (never seen)."""
    d = np.abs(points[:, :2] - np.array(corner))
    return points[~((d[:, 0] < width / 2 + 1e-9) & (d[:, 1] < width / 2 + 1e-9))]


@pytest.mark.parametrize("seed", [0, 1])
def test_an_outline_gap_wider_than_two_alpha_is_still_filled(seed):
    """A corner never seen (0.3 m > 2·alpha of wall missing at every height) leaves each z slice's
    outline open; filling the slice's holes then failed (−42 to −58 %). The ray vote fills it but a
    lens at the gap (measured −5.8 % for the box, −1.8 to −2.5 % for the L's inner corner; −3.6 to −4.1
    and −0.4 to −1.3 % while the closing's skin, which also lines the lens, counted as solid)."""
    box = box_surface((0.0, 0.0, 0.75), (1.0, 0.8, 1.5), 0.0, 0.05, SIDES)[0]
    shape = alpha_shape(_noisy(_without_strip(box, (-0.5, -0.4), 0.3), seed))
    assert shape.volume == pytest.approx(BOX_TRUTH, rel=0.06)
    prism = prism_surface(L_FOOTPRINT, 0.0, 1.0, 0.05, top=False, bottom=False)[0]
    shape = alpha_shape(_noisy(_without_strip(prism, (0.6, 0.6), 0.3), seed))
    assert shape.volume == pytest.approx(L_TRUTH, rel=0.05)
    assert mesh_volume(shape.vertices, shape.faces) == pytest.approx(shape.volume, rel=1e-9)


def test_slice_vote_fills_gapped_rings_but_not_concave_outsides():
    walls = np.zeros((40, 40, 1), dtype=bool)
    walls[5:35, 5:8] = walls[5:35, 32:35] = walls[5:8, 5:35] = True
    walls[32:35, 5:35] = True
    walls[32:35, 17:23] = False  # a gap 6 cells wide in one side
    inside = enclosed_in_slices(walls)
    assert inside[20, 20, 0] and inside[10, 10, 0]  # the middle and a far corner
    assert not inside[33, 20, 0] and not inside[38, 20, 0]  # in the gap and outside it
    assert inside[8:32, 8:32].mean() > 0.9  # all but a lens next to the gap
    # Outside an L's concave corner (3/4 enclosed at most) and between two parallel walls 6 cells apart
    # and 18 long (the mock-up's pillar and far face): open. (A passage longer than ~5 times its width
    # is more than 7/8 enclosed at its middle and is filled: documented.)
    ell = np.zeros((40, 40, 1), dtype=bool)
    ell[5:35, 5:20] = ell[5:20, 5:35] = True
    passage = np.zeros((40, 40, 1), dtype=bool)
    passage[11:29, 10:16] = passage[11:29, 22:28] = True
    assert not enclosed_in_slices(ell)[22:, 22:].any()
    assert not enclosed_in_slices(passage).any()
