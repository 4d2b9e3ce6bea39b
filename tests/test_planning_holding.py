"""planning.holding: Inspect's hold_standoff corrections of the next view pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.holding import HoldParams, cleared, held_view, unless_stalled
from flie_bt.planning.inspection import ViewPose


def _params(corner_view: bool = False, stall_steps: int = 3) -> HoldParams:
    return HoldParams(
        d_safety=1.0,
        gap_tolerance=0.15,
        gap_turn_deg=90.0,
        passage_standoff=0.7,
        corner_turn_deg=45.0,
        corner_view=corner_view,
        stall_steps=stall_steps,
        position_tolerance=0.1,
        yaw_tolerance=0.1,
        exclude_radius=0.5,
    )


def _face(axis: int, at: float, lo: float, hi: float) -> np.ndarray:
    """Points 5 cm apart on a vertical face ``axis`` = ``at`` (0: x, 1: y), from ``lo`` to ``hi``."""
    us, zs = np.meshgrid(np.arange(lo, hi + 1e-9, 0.05), np.arange(0.0, 2.0, 0.05))
    fixed = np.full(us.size, at)
    cols = [fixed, us.ravel()] if axis == 0 else [us.ravel(), fixed]
    return np.column_stack([*cols, zs.ravel()])


def test_a_step_that_comes_too_near_a_face_is_held_at_d_safety_facing_the_same_way():
    wall = _face(0, 0.0, -2.0, 2.0)
    held, wing = held_view(
        np.array([-1.0, 0.0, 1.0]), ViewPose(np.array([-0.6, 0.37, 1.0]), 0.2), wall, None, _params()
    )
    assert wing is None and held.yaw == 0.2
    assert float(np.min(np.linalg.norm(wall - held.position, axis=1))) == pytest.approx(1.0, abs=0.005)
    assert held.position[0] == pytest.approx(-1.0, abs=0.005)  # pushed out, off the 5 cm point grid


def test_at_a_concave_corner_the_view_turns_to_the_next_wing_or_looks_half_way_first():
    """A wall at x = 0 (y ≤ 1) meets a wing at y = 1: the step along the wall is held d_safety from
    both, and the view turns to face the wing (+y); with corner_view it looks half-way first."""
    corner = np.vstack([_face(0, 0.0, -2.0, 1.0), _face(1, 1.0, -2.0, 0.0)])
    here, planned = np.array([-1.0, 0.0, 1.0]), ViewPose(np.array([-1.0, 0.37, 1.0]), 0.0)
    held, wing = held_view(here, planned, corner, None, _params())
    np.testing.assert_allclose(held.position, [-1.0, 0.0, 1.0], atol=1e-6)
    assert wing is None and held.yaw == pytest.approx(math.pi / 2)
    first, then = held_view(here, planned, corner, None, _params(corner_view=True))
    assert first.yaw == pytest.approx(math.pi / 4)
    assert then is not None and then.yaw == pytest.approx(math.pi / 2)
    np.testing.assert_array_equal(then.position, first.position)


def test_a_wing_that_is_a_finished_structure_holds_the_standoff_but_keeps_the_view():
    """The same corner, the wing being a finished structure's face (its POIs along y = 1): the pose is
    held d_safety from it as before, but the view stays on the wall it follows."""
    corner = np.vstack([_face(0, 0.0, -2.0, 1.0), _face(1, 1.0, -2.0, 0.0)])
    finished = np.array([[x, 1.0, 1.0] for x in (-1.5, -1.0, -0.5)])
    here, planned = np.array([-1.0, 0.0, 1.0]), ViewPose(np.array([-1.0, 0.37, 1.0]), 0.0)
    held, wing = held_view(here, planned, corner, None, _params(corner_view=True), finished)
    np.testing.assert_allclose(held.position, [-1.0, 0.0, 1.0], atol=1e-6)
    assert wing is None and held.yaw == 0.0
    far = finished + np.array([0.0, 3.0, 0.0])  # another structure's POIs, not this wing's
    held, wing = held_view(here, planned, corner, None, _params(), far)
    assert held.yaw == pytest.approx(math.pi / 2)


def test_a_loop_standing_still_takes_the_planned_step_once_every_stall_steps():
    here = ViewPose(np.array([0.0, 0.0, 1.0]), 0.5)
    planned = ViewPose(np.array([0.0, 0.37, 1.0]), 0.5)
    still = ViewPose(np.array([0.02, 0.01, 1.0]), 0.52)
    moving = ViewPose(np.array([0.0, 0.3, 1.0]), 0.5)
    p = _params(stall_steps=3)
    assert unless_stalled(0, here, planned, still, p) == (still, 1, False)
    assert unless_stalled(1, here, planned, still, p) == (still, 2, False)
    assert unless_stalled(2, here, planned, still, p) == (planned, 0, True)
    assert unless_stalled(2, here, planned, moving, p) == (moving, 0, False)
    turned = ViewPose(here.position, 0.5 + 0.2)  # same spot, turned more than yaw_tolerance: not still
    assert unless_stalled(2, here, planned, turned, p) == (turned, 0, False)
    assert unless_stalled(99, here, planned, still, _params(stall_steps=0)) == (still, 100, False)


def test_a_loop_going_round_a_few_poses_stands_still_too():
    """Benchmark gen903: pushed back and forth between a hall's end and a low block, the loop went round
    six poses 0.4 m across for 650 s; no held pose was the last capture pose, each was one of a few
    steps before."""
    ring = [ViewPose(np.array([x, y, 1.0]), 0.5) for x, y in ((0.0, 0.0), (0.3, 0.0), (0.3, 0.3), (0.0, 0.3))]
    here, planned = ring[3], ViewPose(np.array([-0.37, 0.3, 1.0]), 0.5)
    back = ViewPose(ring[0].position + np.array([0.02, 0.01, 0.0]), 0.52)  # where it was 3 steps before
    p = _params(stall_steps=3)
    assert unless_stalled(0, here, planned, back, p) == (back, 0, False)  # the last pose alone: moving
    assert unless_stalled(0, here, planned, back, p, ring[:3]) == (back, 1, False)
    assert unless_stalled(2, here, planned, back, p, ring[:3]) == (planned, 0, True)
    away = ViewPose(np.array([-0.37, 0.3, 1.0]), 0.5)
    assert unless_stalled(2, here, planned, away, p, ring[:3]) == (away, 0, False)


def test_a_refused_pose_moves_just_clear_of_its_obstacle_unless_that_is_into_something_else():
    planned = ViewPose(np.array([0.0, 0.0, 1.0]), 1.0)
    obstacle = np.array([0.5, 0.0, 1.0])
    moved = cleared(planned, obstacle, 0.6, 0.1, np.zeros((0, 3)), None)
    assert moved is not None and moved.yaw == 1.0
    np.testing.assert_allclose(moved.position, [-0.2, 0.0, 1.0])  # 0.6 + 0.1 from the obstacle
    behind = np.array([[-0.5, 0.0, 1.0]])  # 0.3 m behind the moved pose: less than 0.7 - 0.05
    assert cleared(planned, obstacle, 0.6, 0.1, behind, None) is None
    assert cleared(planned, obstacle, 0.6, 0.1, np.zeros((0, 3)), behind) is None
