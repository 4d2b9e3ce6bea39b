"""Metrics against ground truth: coverage with a known unseen face, clearance, standoff, path, time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.report.metrics import (
    behaviour_mask,
    coverage,
    faces_a_gap,
    min_clearance,
    mission_time,
    path_length,
    rising_edges,
    standoff_errors,
)
from flie_bt.report.truth import StructureTruth, box_surface, box_truth

BOX = box_truth("block", (0.0, 0.0, 0.5), (1.0, 1.0, 1.0))  # faces 1 m², 400 samples each


def _scan(faces, seed=0, noise=0.005, spacing=0.05):
    """A synthetic voxelised depth scan of some of the box's faces (offset grid, noisy)."""
    p, _ = box_surface((0.0, 0.0, 0.5), (1.0, 1.0, 1.0), 0.0, spacing, faces)
    return p + np.random.default_rng(seed).normal(0.0, noise, p.shape)


def test_coverage_with_a_known_unseen_face():
    """Three of four side faces seen: side coverage 3/4; with top and bottom, 3/6."""
    cloud = _scan(("+x", "-x", "+y"), noise=0.002)
    assert coverage(cloud, [BOX], tolerance=0.02).per_structure["block"] == pytest.approx(0.75)
    assert coverage(cloud, [BOX], tolerance=0.02, sides_only=False).mean == pytest.approx(0.5)
    # With the default 0.1 m tolerance the seen faces' edge points also cover the two sample columns
    # (0.025 and 0.075 m from each edge) of the unseen face nearest to them: 4 of its 20 columns.
    assert coverage(cloud, [BOX]).mean == pytest.approx((3 + 4 / 20) / 4)


def test_coverage_partial_face_min_z_and_weights():
    cloud = _scan(("+x", "-x", "+y", "-y"))
    cloud = cloud[cloud[:, 2] > 0.2]  # what the ground mask leaves
    assert coverage(cloud, [BOX], tolerance=0.03).mean == pytest.approx(0.8, abs=0.02)
    assert coverage(cloud, [BOX], tolerance=0.03, min_z=0.2).mean == pytest.approx(1.0)
    # Area weights: a face sampled 4x as densely does not count 4x.
    dense, dn = box_surface((0, 0, 0.5), (1, 1, 1), 0.0, 0.025, ("+x",))
    sparse, sn = box_surface((0, 0, 0.5), (1, 1, 1), 0.0, 0.05, ("-x",))
    pts, nrm = np.vstack([dense, sparse]), np.vstack([dn, sn])
    areas = np.concatenate([np.full(len(dense), 0.025**2), np.full(len(sparse), 0.05**2)])
    s = StructureTruth("two", pts, nrm, 1.0, surface_areas=areas)
    assert coverage(sparse, [s], tolerance=0.01).mean == pytest.approx(0.5)


def test_coverage_mean_over_structures_and_empty_cloud():
    other = box_truth("other", (5.0, 0.0, 0.5), (1.0, 1.0, 1.0))
    cov = coverage(_scan(("+x", "-x", "+y", "-y")), [BOX, other])
    assert cov.per_structure == {"block": 1.0, "other": 0.0} and cov.mean == 0.5
    assert coverage(np.zeros((0, 3)), [BOX]).mean == 0.0
    assert math.isnan(coverage(np.zeros((0, 3)), []).mean)


def test_clearance_from_boxes_and_from_samples():
    path = np.array([[2.0, 0.0, 0.5], [1.5, 0.0, 0.5], [1.2, 0.3, 0.5], [3.0, 3.0, 3.0]])
    assert min_clearance(path, [BOX]) == pytest.approx(0.7)  # exact, from the box
    assert min_clearance(path, surface_points=BOX.surface_points) == pytest.approx(0.7, abs=0.03)
    assert min_clearance([[0.0, 0.0, 0.5]], [BOX]) == pytest.approx(-0.5)  # inside the block
    assert math.isnan(min_clearance(np.zeros((0, 3)), [BOX]))


def test_standoff_path_time_and_counts():
    d = np.array([1.0, 1.1, np.nan, 0.8, 5.0])
    mask = behaviour_mask(["Inspect", "Inspect", "Inspect", "inspect_level", "ExploreE2"], ["Inspect"])
    assert mask.tolist() == [True, True, True, True, False]
    mean, mx = standoff_errors(d, 1.0, mask)
    assert mean == pytest.approx(0.1) and mx == pytest.approx(0.2)
    assert all(math.isnan(x) for x in standoff_errors(d, 1.0, np.zeros(5, bool)))
    p = np.array([[0, 0, 0], [3, 4, 0], [np.nan, 0, 0], [3, 4, 0], [3, 4, 2]], dtype=float)
    assert path_length(p) == pytest.approx(7.0)
    assert mission_time(np.array([0.5, 1.0, 10.5])) == 10.0 and mission_time(np.array([1.0])) == 0.0
    assert rising_edges(np.array([1, 1, 0, 0, 1, 1, 1, 0, 1])) == 3 and rising_edges(np.array([])) == 0


@pytest.mark.parametrize("yaw", [0.0, 0.5])
def test_sides_facing_a_gap_narrower_than_the_limit_are_left_out_of_coverage(yaw):
    # two 1 x 3 x 2 m blocks 1.2 m apart (a narrow yard), the pair turned by ``yaw`` about the origin
    c, s = math.cos(yaw), math.sin(yaw)
    a = box_truth("a", (0.0, 0.0, 1.0), (1.0, 3.0, 2.0), yaw)
    b = box_truth("b", (2.2 * c, 2.2 * s, 1.0), (1.0, 3.0, 2.0), yaw)
    boxes = np.vstack([a.boxes, b.boxes])
    facing = faces_a_gap(a.surface_points, a.surface_normals, boxes, 2.0)
    across = np.array([c, s, 0.0])  # a's face towards b: its normal points along ``across``
    assert np.all(facing == (a.surface_normals @ across > 0.99))
    assert not faces_a_gap(a.surface_points, a.surface_normals, boxes, 1.1).any()  # the gap is 1.2 m
    everything = np.vstack([a.surface_points, b.surface_points])  # a cloud that sees all of it
    full = coverage(everything, [a, b], min_gap=2.0)
    assert full.mean == pytest.approx(1.0)
    assert full.gap_fraction == pytest.approx(12.0 / 32.0, abs=0.01)  # two 3 x 2 faces of 32 m² of sides
    outside = everything[np.abs((everything - [1.1 * c, 1.1 * s, 0]) @ across) > 0.65]  # not the yard
    assert coverage(outside, [a, b], min_gap=2.0).mean == pytest.approx(1.0)
    # without the gap rule the yard's faces count (bar the bands within 0.1 m of their edges' neighbours)
    assert 20.0 / 32.0 < coverage(outside, [a, b]).mean < 20.0 / 32.0 + 0.05


def test_a_narrow_yards_far_end_faces_a_gap_a_concave_corner_does_not():
    base = box_truth("base", (0.6, -0.25, 1.0), (2.2, 0.5, 2.0))  # its +y face, y = 0, is the yard's end
    arm_1 = box_truth("arm_1", (-0.25, 1.0, 1.0), (0.5, 2.0, 2.0))  # inner face x = 0
    arm_2 = box_truth("arm_2", (1.45, 1.0, 1.0), (0.5, 2.0, 2.0))  # inner face x = 1.2: a 1.2 m yard
    end = (base.surface_normals[:, 1] > 0.99) & (base.surface_points[:, 0] > 0.05)
    end &= base.surface_points[:, 0] < 1.15  # the yard's end face, off its edges
    u = np.vstack([base.boxes, arm_1.boxes, arm_2.boxes])
    assert faces_a_gap(base.surface_points[end], base.surface_normals[end], u, 2.0).all()
    l_shape = np.vstack([base.boxes, arm_1.boxes])  # the same corner with one arm: an L's inner corner
    assert not faces_a_gap(base.surface_points[end], base.surface_normals[end], l_shape, 2.0).any()
