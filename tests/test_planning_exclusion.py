"""planning.exclusion: what of a cloud does not count (finished structures, E1's face and gap)."""

from __future__ import annotations

import numpy as np

from flie_bt.planning.exclusion import continuation, exclude_near, facing_pois, within_gap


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


def test_only_pois_seen_from_this_side_of_their_face_are_faced():
    """A wall at x = 0 seen from x = -1 (POI at y = 0) and its far side seen from x = +1 (y = 1)."""
    pois = np.array([[0.0, 0.0, 1.0], [0.1, 1.0, 1.0]])
    views = np.array([[-1.0, 0.0, 1.0], [1.1, 1.0, 1.0]])
    np.testing.assert_array_equal(facing_pois(pois, views, np.array([-1.0, 2.0, 1.0])), pois[:1])
    np.testing.assert_array_equal(facing_pois(pois, views, np.array([1.0, 2.0, 1.0])), pois[1:])
    assert facing_pois(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3)).shape == (0, 3)


def test_the_gap_filter_keeps_what_is_within_reach_horizontally():
    cloud = np.array([[1.0, 0.0, 9.0], [2.9, 0.0, 1.0], [0.0, 3.1, 1.0]])
    np.testing.assert_array_equal(within_gap(cloud, np.array([0.0, 0.0, 1.0]), 3.0), cloud[:2])


def test_a_continuation_leaves_out_the_faced_loop_surface_and_what_lies_beyond_the_gap():
    """The loop went along a wall at x = 0 (views from x = -1); from (-1, 2) the face just inspected
    is left out, the wall's next section 1.5 m on counts, a tower 4 m away does not."""
    level = np.array([[0.0, y, 1.0] for y in (0.0, 0.4, 0.8)])
    views = level + np.array([-1.0, 0.0, 0.0])
    face = np.array([[0.0, y, 1.0] for y in (0.7, 0.9)])
    section = np.array([[0.0, 2.3, 1.0], [0.0, 2.5, 1.0]])
    tower = np.array([[0.0, 4.9, 1.0]])
    cloud = np.vstack([face, section, tower])
    here = np.array([-1.0, 2.0, 1.0])
    np.testing.assert_array_equal(continuation(cloud, here, level, views, 0.25, 2.8), section)
    np.testing.assert_array_equal(continuation(cloud, here, level, views, None, 0.0), cloud)
    np.testing.assert_array_equal(
        continuation(cloud, here, level, views, 0.25, 0.0), np.vstack([section, tower])
    )
    # without one view per POI every POI of the loop is left out, whatever side it was seen from
    np.testing.assert_array_equal(
        continuation(cloud, here, level, views[:1], 0.25, 0.0), np.vstack([section, tower])
    )
    np.testing.assert_array_equal(continuation(cloud, here, [], [], 0.25, 2.8), cloud)
