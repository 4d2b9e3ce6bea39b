"""Shared helpers: exclusion of inspected structures, the approach pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.behaviours import BEHAVIOURS
from flie_bt.behaviours.common import approach_pose, exclude_near, fmt_xyz


def test_exclusion_is_a_vertical_cylinder_around_each_poi():
    cloud = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 5.0], [0.4, 0.0, 1.0], [0.6, 0.0, 1.0], [3.0, 3.0, 1.0]])
    kept = exclude_near(cloud, np.array([[0.0, 0.0, 1.0]]), 0.5)
    np.testing.assert_array_equal(kept, cloud[3:])
    np.testing.assert_array_equal(exclude_near(cloud, None, 0.5), cloud)
    np.testing.assert_array_equal(exclude_near(cloud, np.zeros((0, 3)), 0.5), cloud)
    np.testing.assert_array_equal(exclude_near(cloud, np.array([[0.0, 0.0, 1.0]]), 0.0), cloud)
    assert exclude_near(np.zeros((0, 3)), np.ones((1, 3)), 1.0).shape == (0, 3)


def test_exclusion_handles_many_pois_in_blocks():
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-5, 5, (200, 3))
    pois = rng.uniform(-5, 5, (1000, 3))
    kept = exclude_near(cloud, pois, 0.3)
    d = np.sqrt(((kept[:, None, :2] - pois[None, :, :2]) ** 2).sum(-1)).min(1)
    assert (d >= 0.3).all()
    dropped = len(cloud) - len(kept)
    all_d = np.sqrt(((cloud[:, None, :2] - pois[None, :, :2]) ** 2).sum(-1)).min(1)
    assert dropped == int((all_d < 0.3).sum())


def test_approach_stops_d_safety_short_horizontally_and_faces_the_point():
    pose = approach_pose(np.array([0.0, 0.0, 1.0]), np.array([3.0, 4.0, 0.2]), 1.0, 0.0)
    np.testing.assert_allclose(pose.position, [2.4, 3.2, 1.0])
    assert pose.yaw == pytest.approx(math.atan2(4, 3))


def test_approach_never_backs_off_and_handles_a_point_overhead():
    pose = approach_pose(np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 1.0]), 1.0, 0.0)
    np.testing.assert_allclose(pose.position, [0.0, 0.0, 1.0])
    assert pose.yaw == pytest.approx(0.0)
    pose = approach_pose(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 3.0]), 1.0, 0.7)
    assert pose.yaw == 0.7


def test_fmt_and_shared_names_mean_the_same_everywhere():
    assert fmt_xyz(np.array([1, 2, 3])) == "(1.00, 2.00, 3.00)"
    seen = {}
    for cls in BEHAVIOURS.values():
        for p in cls.PARAMETERS:
            if p.name in seen:
                other = seen[p.name]
                assert (p.type, p.unit) == (other.type, other.unit), p.name
            seen[p.name] = p
