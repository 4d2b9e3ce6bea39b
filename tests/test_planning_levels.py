"""planning.levels: the end test judged per loop, and the altitude that puts the foot in view."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.levels import (
    LevelState,
    along_loop,
    foot_altitude,
    inside_loop,
    last_loop,
    level_finished,
    loop_complete,
    observe,
    open_part,
    reaches_top,
)


def face(x: float, z_top: float, z_bottom: float = 0.2) -> np.ndarray:
    """Points of a face at x, from z_bottom to z_top, y -1..1."""
    y, z = np.meshgrid(np.linspace(-1, 1, 21), np.arange(z_bottom, z_top + 1e-9, 0.05))
    return np.column_stack([np.full(y.size, x), y.ravel(), z.ravel()])


def test_a_low_structure_is_not_finished_before_its_loop_is():
    """The paper's test on one frame: nothing above the 1.0 m altitude, so finished at once."""
    low = face(1.0, 0.8)
    state = observe(LevelState(), low, np.array([0.0, 0.0, 1.0]), 57.0, 5.0)
    assert state.top_z == pytest.approx(0.8) and state.steps == 1
    # The loop's verdict is only asked for when the loop is complete: here, what it saw is below 1.54 m.
    assert level_finished(state, 1.54)


def test_any_frame_of_the_loop_above_the_next_level_means_another_level():
    position = np.array([0.0, 0.0, 1.0])
    state = LevelState()
    for top in (1.2, 1.3, 1.7, 1.2):  # one face of the loop reaches 1.7 m
        state = observe(state, face(1.0, top), position, 57.0, 5.0)
    assert state.top_z == pytest.approx(1.7) and not level_finished(state, 1.54)


def test_cut_off_by_the_top_of_the_view_in_most_frames_means_another_level():
    position = np.array([0.0, 0.0, 1.0])
    tall = face(1.0, 1.53)  # up to the view's top edge (28.5° at 1 m is 1.543 m)
    assert reaches_top(tall, position, 57.0, 5.0) and not reaches_top(face(1.0, 1.3), position, 57.0, 5.0)
    corner_only = LevelState()
    most = LevelState()
    for k in range(10):
        corner_only = observe(corner_only, tall if k == 3 else face(1.0, 1.3), position, 57.0, 5.0)
        most = observe(most, tall if k < 6 else face(1.0, 1.3), position, 57.0, 5.0)
    assert corner_only.cut_off == 1 and level_finished(corner_only, 1.6)
    assert most.cut_off == 6 and not level_finished(most, 1.6)
    assert not level_finished(corner_only, 1.6, top_fraction=0.1)


def test_a_run_of_cut_off_frames_is_a_taller_part_and_means_another_level():
    """A tower in a cluster with a low block: the loop round both is cut off only beside the tower, a
    fifth of its frames but all in a row (held-out gen926); a corner's top edges come a frame at a time."""
    position = np.array([0.0, 0.0, 1.0])
    tall, low = face(1.0, 1.53), face(1.0, 1.3)
    tower, corners = LevelState(), LevelState()
    for k in range(30):
        tower = observe(tower, tall if 10 <= k < 16 else low, position, 57.0, 5.0)
        corners = observe(corners, tall if k % 5 == 0 else low, position, 57.0, 5.0)
    assert tower.cut_off == 6 and tower.longest_run == 6 and corners.cut_off == 6 and corners.longest_run == 1
    assert level_finished(tower, 1.6)  # by the fraction alone: 6 of 30
    assert not level_finished(tower, 1.6, top_run=5) and level_finished(corners, 1.6, top_run=5)
    assert level_finished(tower, 1.6, top_run=0)


def test_the_foot_altitude_puts_the_foot_inside_the_view():
    h = foot_altitude(0.2, 1.0, 57.0, 5.0)
    assert h == pytest.approx(0.2 + math.tan(math.radians(23.5)))
    assert h - 1.0 * math.tan(math.radians(28.5)) < 0.2  # the view's bottom edge is below the foot
    assert 1.0 - 1.0 * math.tan(math.radians(28.5)) > 0.45  # from the take-off altitude it was not
    with pytest.raises(ValueError, match="margin_deg"):
        foot_altitude(0.2, 1.0, 57.0, 30.0)


def test_inside_loop_is_what_the_base_loop_went_round():
    ring = np.array([[0.5, -1.5, 0.6], [3.5, -1.5, 0.6], [3.5, 1.5, 0.6], [0.5, 1.5, 0.6]])
    points = np.array([[2.0, 0.0, 1.2], [2.0, 3.0, 1.2], [-1.0, 0.0, 0.3], [3.4, 1.4, 2.0]])
    np.testing.assert_array_equal(inside_loop(points, ring), [True, False, False, True])
    np.testing.assert_array_equal(inside_loop(points, ring[::-1]), [True, False, False, True])  # either way
    # a loop that doubles back at a corner (a corner view, a backed-off step) still encloses its middle
    doubled = np.insert(ring, 2, [[3.2, -1.2, 0.6], [3.5, -1.5, 0.6]], axis=0)
    np.testing.assert_array_equal(inside_loop(points, doubled), [True, False, False, True])
    assert inside_loop(points, ring[:2]).all()  # two poses enclose nothing: everything counts


def test_a_loop_is_complete_on_a_revisit_or_after_max_loop_steps():
    state = LevelState(top_z=1.0, cut_off=0, steps=7)
    assert loop_complete(state, visited=True, max_loop_steps=0)
    assert not loop_complete(state, visited=False, max_loop_steps=0)  # 0: no limit
    assert not loop_complete(state, visited=False, max_loop_steps=8)
    assert loop_complete(state, visited=False, max_loop_steps=7)


def test_the_last_loop_is_the_max_levels_th_or_one_that_saw_nothing_above_the_next_level():
    low = LevelState(top_z=1.2, cut_off=0, steps=10)
    assert last_loop(low, level=0, next_altitude=1.5, max_levels=0, top_fraction=0.5)
    tall = LevelState(top_z=3.0, cut_off=0, steps=10)
    assert not last_loop(tall, level=0, next_altitude=1.5, max_levels=0, top_fraction=0.5)
    assert not last_loop(tall, level=0, next_altitude=1.5, max_levels=2, top_fraction=0.5)
    assert last_loop(tall, level=1, next_altitude=2.0, max_levels=2, top_fraction=0.5)
    cut = LevelState(top_z=1.2, cut_off=6, steps=10)  # most frames reached the view's top edge
    assert not last_loop(cut, level=0, next_altitude=1.5, max_levels=0, top_fraction=0.5)


def test_a_part_cut_off_below_that_this_loop_did_not_go_round_is_left_open_with_its_neighbours():
    """The loop below saw POIs 0, 2 and 3 cut off by the top of the view; this loop went round the square
    x, y in [0, 2] only. POI 0 is inside it (gone round); 2 and 3 are outside, and 4, outside within the
    radius of 3 (the same part seen uncut), goes with them; 5, outside but far, does not."""
    pois = np.array(
        [[1.0, 1.0, 0.6], [1.5, 0.5, 0.6], [3.0, 1.0, 0.6], [3.0, 1.3, 0.6], [3.2, 1.5, 0.6], [6.0, 6.0, 0.6]]
    )
    views = np.array([[x, y, 1.2] for x, y in ((-0.5, -0.5), (2.5, -0.5), (2.5, 2.5), (-0.5, 2.5))])
    assert open_part(pois, [0, 2, 3], views, 0.5) == [2, 3, 4]
    assert open_part(pois, [0], views, 0.5) == []
    assert open_part(pois, [], views, 0.5) == []
    assert open_part(pois, [2], views[:2], 0.5) == []  # two positions enclose nothing


def test_along_loop_is_the_first_pose_a_step_on_from_the_nearest_round_the_end():
    ring = np.array([[x, y, 0.6] for x, y in ((0, 0), (1, 0), (2, 0), (2, 1), (0, 1))], dtype=float)
    assert along_loop(ring, np.array([0.9, -0.2, 1.4]), 0.75) == 2
    assert along_loop(ring, np.array([0.9, -0.2, 1.4]), 1.5) == 3
    assert along_loop(ring, np.array([0.1, 1.1, 1.4]), 0.75) == 0  # round the end
    assert along_loop(ring, np.zeros(3), 100.0) is None and along_loop(ring[:2], np.zeros(3), 0.5) is None
