"""planning.approach: the pose short of what exploration found, backed off what lies near it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.approach import (
    approach_blocked,
    approach_pose,
    back_off,
    below_view,
    near_any,
    part_top,
    standoff_pose,
)
from flie_bt.planning.inspection import ViewPose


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


def _wall(x: float) -> np.ndarray:
    """A wall across the x axis at ``x``: points 5 cm apart in y and z."""
    ys, zs = np.meshgrid(np.arange(-2.0, 2.0, 0.05), np.arange(0.0, 2.0, 0.05))
    return np.column_stack([np.full(ys.size, x), ys.ravel(), zs.ravel()])


def test_back_off_stops_where_the_pose_is_clear_of_a_nearer_surface():
    """The target is 1 m short of a far point, but a wall 0.5 m beyond it is nearer: the pose backs
    off towards the start until d_safety from the wall, in 5 cm steps, keeping its yaw."""
    start = np.array([0.0, 0.0, 1.0])
    target = ViewPose(np.array([3.0, 0.0, 1.0]), 0.3)
    backed = back_off(target, start, _wall(3.5), 1.0)
    assert backed.yaw == 0.3
    gap = float(np.min(np.linalg.norm(_wall(3.5) - backed.position, axis=1)))
    assert 1.0 <= gap < 1.0 + 0.05 + 1e-9
    np.testing.assert_allclose(backed.position[1:], [0.0, 1.0])


def test_back_off_keeps_a_clear_target_and_takes_the_clearest_point_when_none_is_clear():
    start = np.array([0.0, 0.0, 1.0])
    target = ViewPose(np.array([2.0, 0.0, 1.0]), 0.0)
    assert back_off(target, start, _wall(4.0), 1.0) == target  # clear where it is
    assert back_off(target, start, np.zeros((0, 3)), 1.0) is target
    cramped = back_off(target, start, _wall(0.5), 1.0)  # nowhere on the line is 1 m from it
    np.testing.assert_allclose(cramped.position, [2.0, 0.0, 1.0])  # farthest from the wall


def test_an_approach_backed_off_to_the_vehicle_is_blocked_only_when_the_point_is_far():
    here = np.array([0.0, 0.0, 1.0])
    stay = ViewPose(np.array([0.05, 0.0, 1.0]), 0.0)
    assert approach_blocked(stay, here, np.array([3.0, 0.0, 1.0]), 1.0, 0.1)
    assert not approach_blocked(stay, here, np.array([1.05, 0.0, 1.0]), 1.0, 0.1)  # already at standoff
    go = ViewPose(np.array([2.0, 0.0, 1.0]), 0.0)
    assert not approach_blocked(go, here, np.array([3.0, 0.0, 1.0]), 1.0, 0.1)


def test_near_any_is_strictly_within_the_radius():
    tried = [ViewPose(np.array([1.0, 0.0, 1.0]), 0.0), ViewPose(np.array([5.0, 5.0, 1.0]), 0.0)]
    assert near_any(tried, ViewPose(np.array([1.5, 0.5, 1.0]), 2.0), 1.0)
    assert not near_any(tried, ViewPose(np.array([2.0, 0.0, 1.0]), 0.0), 1.0)
    assert not near_any([], ViewPose(np.zeros(3), 0.0), 1.0)
    # facing: within max_turn of the pose's yaw as well (the wrap taken the short way)
    assert near_any(tried, ViewPose(np.array([1.5, 0.5, 1.0]), 0.5), 1.0, max_turn=0.75)
    assert not near_any(tried, ViewPose(np.array([1.5, 0.5, 1.0]), 2.0), 1.0, max_turn=0.75)
    assert near_any([ViewPose(np.zeros(3), 3.1)], ViewPose(np.zeros(3), -3.1), 1.0, max_turn=0.2)


def test_part_top_is_the_highest_point_near_the_poi_horizontally():
    cloud = np.array([[2.0, 0.0, 0.5], [2.0, 0.5, 1.0], [2.0, 3.0, 2.5], [5.0, 0.0, 3.0]])
    assert part_top(cloud, np.array([2.0, 0.0, 0.5]), 1.0) == pytest.approx(1.0)
    assert part_top(np.zeros((0, 3)), np.array([2.0, 0.0, 0.5]), 1.0) == pytest.approx(0.5)


def test_a_part_lower_than_the_view_reaches_at_the_standoff_is_below_the_view():
    """From 2 m at 1 m, 57° with 5° margin, the view reaches down to 2 - tan(23.5°) = 1.565 m."""
    assert below_view(1.5, 2.0, 1.0, 57.0, 5.0)
    assert not below_view(1.6, 2.0, 1.0, 57.0, 5.0)
    assert not below_view(1.5, 2.0, 1.0, 57.0, 0.0)  # 2 - tan(28.5°) = 1.457 m


def test_a_standoff_pose_is_d_safety_out_from_the_point_on_the_vehicle_s_side_at_the_altitude():
    far = standoff_pose(np.array([0.0, 0.0, 2.0]), np.array([3.0, 4.0, 0.5]), 1.0, 0.7, 0.0)
    np.testing.assert_allclose(far.position, [2.4, 3.2, 0.7])
    assert far.yaw == pytest.approx(math.atan2(4, 3))
    above = standoff_pose(np.array([0.6, 0.0, 1.4]), np.array([0.0, 0.0, 0.7]), 1.0, 0.7, 0.0)
    np.testing.assert_allclose(above.position, [1.0, 0.0, 0.7])  # 0.6 m out, over the part: back out
    assert abs(above.yaw) == pytest.approx(math.pi)
