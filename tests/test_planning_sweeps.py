"""planning.sweeps: the views an exploration policy flies through."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.exploration import e1_headings
from flie_bt.planning.inspection import ViewPose
from flie_bt.planning.sweeps import (
    Sweep,
    anchor_correction,
    backtrack_route,
    backtrack_sweep,
    backtrack_views,
    joined,
    open_part_views,
    spaced,
    turn_on_spot,
)

LOOP = [
    ViewPose(np.array(p), yaw) for p, yaw in (((0.0, -1.0, 1.0), math.pi / 2), ((1.0, -1.0, 1.0), math.pi))
]


def test_a_turn_on_the_spot_keeps_the_position_and_takes_each_heading():
    headings = e1_headings(0.3, math.radians(86.0))
    sweep = turn_on_spot(np.array([1.0, 2.0, 1.5]), headings)
    assert [v.yaw for v in sweep.views] == [float(y) for y in headings]
    assert all(np.array_equal(v.position, [1.0, 2.0, 1.5]) for v in sweep.views)
    assert sweep.transits == sweep.anchors == frozenset()


def test_backtracking_reverses_the_loop_looking_outward_with_an_anchor_before_each_view():
    outward = backtrack_views(LOOP, 0.3, reanchor=False)
    assert [v.yaw for v in outward] == pytest.approx([0.0, -math.pi / 2])
    np.testing.assert_allclose(outward[0].position, [1.3, -1.0, 1.0])  # 0.3 m out along its heading
    anchored = backtrack_views(LOOP, 0.3, reanchor=True)
    assert anchored[0] == LOOP[1] and anchored[1] == outward[0]
    assert anchored[2] == LOOP[0] and anchored[3] == outward[1]


def test_a_backtrack_sweep_numbers_its_transits_and_anchors():
    transit = [ViewPose(np.array([5.0, 0.0, 1.0]), 0.0), ViewPose(np.array([3.0, 0.0, 1.0]), 0.0)]
    views = backtrack_views(LOOP, 0.3, reanchor=True)
    sweep = backtrack_sweep(transit, views, reanchor=True)
    assert sweep.views == (*transit, *views)
    assert sweep.transits == {0, 1} and sweep.anchors == {2, 4}
    assert backtrack_sweep([], views, reanchor=False).anchors == frozenset()
    assert backtrack_sweep([], [], reanchor=True) == Sweep()


def test_the_route_to_the_first_view_follows_the_flown_path_and_stops_short_of_it():
    """Flown along y = 0 then up x = 4: from (0, 0) to the view at (4, 3) the route turns at the corner
    instead of cutting across, and does not repeat the view itself."""
    path = np.array(
        [[x, 0.0, 1.0] for x in np.arange(0.0, 4.01, 0.25)]
        + [[4.0, y, 1.0] for y in np.arange(0.25, 3.01, 0.25)]
    )
    first = ViewPose(np.array([4.0, 3.0, 1.0]), 1.0)
    route = backtrack_route([path], np.array([0.0, 0.0, 1.0]), 0.0, first, 0.6, 0.1)
    assert route and not np.allclose(route[-1].position, first.position)
    assert any(np.allclose(r.position[:2], [4.0, 0.0], atol=0.3) for r in route)
    assert route[0].yaw == pytest.approx(0.0)  # the first leg faces the way it goes, along +x


def test_an_anchor_corrects_the_standoff_along_the_line_to_the_point():
    distance, correction = anchor_correction(np.array([0.0, 0.0, 1.0]), np.array([3.0, 4.0, 0.0]), 1.0)
    assert distance == pytest.approx(5.0)
    np.testing.assert_allclose(correction, [2.4, 3.2])
    distance, correction = anchor_correction(np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.0]), 1.0)
    np.testing.assert_allclose(correction, [-0.4, 0.0])  # too near: backs away
    assert anchor_correction(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 3.0]), 1.0) is None


def test_spaced_keeps_the_last_pose_and_one_every_spacing_back_along_the_loop():
    line = [ViewPose(np.array([0.0, y, 1.0]), 0.0) for y in np.arange(0.0, 2.01, 0.4)]  # 6 poses
    assert spaced(line, 1.0) == [2, 5]  # y = 0.8, 2.0: at least 1 m apart along the loop
    assert spaced(line, 0.0) == list(range(6))
    assert spaced([], 1.0) == []


def test_joined_sweeps_renumber_their_transits_and_anchors():
    views = backtrack_views(LOOP, 0.3, reanchor=True)
    one = backtrack_sweep([ViewPose(np.zeros(3), 0.0)], views, reanchor=True)
    both = joined([one, one])
    n = len(one.views)
    assert both.views == one.views + one.views
    assert both.transits == one.transits | {n + i for i in one.transits}
    assert both.anchors == one.anchors | {n + i for i in one.anchors}


def test_views_back_at_an_open_part_are_the_nearest_loop_poses_spaced_out_facing_it():
    """A square loop round the origin, 2 m out; the open part is at +x, near the loop's first side."""
    ring = [ViewPose(np.array([2.0, y, 0.6]), math.pi) for y in np.arange(-2.0, 2.01, 0.5)]
    ring += [ViewPose(np.array([x, 2.0, 0.6]), -math.pi / 2) for x in np.arange(1.5, -2.01, -0.5)]
    part = np.array([[1.0, y, 1.2] for y in (-0.9, -0.3, 0.3, 0.9)])
    views = open_part_views(ring, part, 1.0)
    assert [float(v.position[1]) for v in views] == [-0.5, 1.0]  # of y -1, -0.5, 0.5, 1: 1 m apart
    assert all(v.position[0] == 2.0 for v in views)
    np.testing.assert_allclose([v.yaw for v in views], [math.atan2(0.2, -1.0), math.atan2(-0.1, -1.0)])
    assert open_part_views(ring, np.zeros((0, 3)), 1.0) == [] and open_part_views([], part, 1.0) == []
