"""planning.trail: routes back along the flown path never cut through what was flown round."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from flie_bt.planning.trail import extend_trail, route_along, route_poses

BOX_MIN, BOX_MAX = np.array([1.5, -0.6]), np.array([2.7, 0.6])  # a 1.2 m box's footprint


def clearance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest horizontal distance from the segment a-b to the box (sampled every 1 cm)."""
    n = max(2, int(np.linalg.norm(b - a) / 0.01))
    pts = a[:2] + np.linspace(0, 1, n)[:, None] * (b[:2] - a[:2])
    gap = np.maximum(np.maximum(BOX_MIN - pts, pts - BOX_MAX), 0.0)
    return float(np.min(np.linalg.norm(gap, axis=1)))


def half_loop(step: float = 0.37) -> np.ndarray:
    """The poses of a loop cut short half-way round the box, 1 m off its faces (as flown)."""
    pts = [np.array([0.5, y, 1.0]) for y in np.arange(0.0, 0.6, step)]
    for a in np.linspace(math.pi, math.pi / 2, 5):  # round the corner at (1.5, 0.6)
        pts.append(np.array([1.5 + math.cos(a), 0.6 + math.sin(a), 1.0]))
    pts += [np.array([x, 1.6, 1.0]) for x in np.arange(1.5, 2.8, step)]
    for a in np.linspace(math.pi / 2, 0.0, 5):
        pts.append(np.array([2.7 + math.cos(a), 0.6 + math.sin(a), 1.0]))
    pts += [np.array([3.7, y, 1.0]) for y in np.arange(0.6, -0.1, -step)]
    return np.array(pts)


def test_the_route_to_the_far_side_follows_the_flown_loop_not_a_straight_line():
    loop = half_loop()
    base, far = loop[0], loop[-1]
    assert clearance(base, far) == 0.0  # straight: through the box
    route = route_along([loop], base, far)
    legs = [base, *route]
    assert all(clearance(a, b) >= 0.85 for a, b in itertools.pairwise(legs))
    np.testing.assert_allclose(route[-1], far)
    assert len(route) < len(loop) / 2  # simplified, not every pose


def test_a_closed_loop_is_left_the_short_way():
    """Once round: the loop's last pose is next to its first, so E3's first view is close by."""
    angles = np.arange(0.0, 2 * math.pi - 0.1, 0.37 / 1.7)  # 1.7 m about the centre, 0.37 m steps
    ring = np.column_stack([2.1 - 1.7 * np.cos(angles), 1.7 * np.sin(angles), np.ones_like(angles)])
    assert np.linalg.norm(ring[-1] - ring[0]) < 0.6
    route = route_along([ring], ring[0], ring[-1])
    assert sum(np.linalg.norm(b - a) for a, b in itertools.pairwise([ring[0], *route])) < 0.6


def test_shortcuts_only_between_flown_points_within_the_link_radius():
    loop = half_loop()
    there_and_back = np.vstack([loop, loop[::-1]])
    route = route_along([there_and_back], loop[-1] + [0.0, 0.0, 0.0], loop[0], link_radius=0.6)
    legs = [loop[-1], *route]
    assert all(clearance(a, b) >= 0.85 for a, b in itertools.pairwise(legs))


def test_no_flown_path_means_straight_and_the_start_joins_the_path_that_reaches_the_goal():
    goal = np.array([1.0, 2.0, 1.0])
    assert [tuple(p) for p in route_along([], np.zeros(3), goal)] == [tuple(goal)]
    apart = [np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]]), np.array([[5.0, 0.0, 1.0], [5.0, 0.3, 1.0]])]
    route = route_along(apart, np.zeros(3), np.array([5.0, 0.3, 1.0]))
    np.testing.assert_allclose(route, [[5.0, 0.0, 1.0], [5.0, 0.3, 1.0]])  # joins where the goal's path is


def test_the_trail_grows_every_spacing_metres():
    trail = np.zeros((0, 3))
    for x in np.arange(0.0, 1.0, 0.05):
        longer = extend_trail(trail, np.array([x, 0.0, 1.0]), 0.25)
        if longer is not trail:
            trail = longer
    np.testing.assert_allclose(trail[:, 0], [0.0, 0.25, 0.5, 0.75], atol=1e-9)


def test_route_poses_face_the_way_they_go_and_end_at_the_goal_yaw():
    points = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 2.0, 1.0]), np.array([0.1, 2.0, 1.0])]
    poses = route_poses(points, 0.3, 1.0)
    assert poses[0].yaw == pytest.approx(0.3)  # where the vehicle is: keeps its heading
    assert poses[1].yaw == pytest.approx(math.pi / 2)  # faces along the 2 m leg
    assert poses[2].yaw == pytest.approx(1.0)
