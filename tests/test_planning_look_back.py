"""Look-back views: d_safety out from what was missed, clear of what was seen, greedy, nearest first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.inspection import ViewPose
from flie_bt.planning.look_back import (
    LookBackParams,
    candidate_poses,
    look_back_views,
    nearest_first,
    takes_in,
)


def face(x: float, y0: float, y1: float, z0: float = 0.5, z1: float = 1.5) -> np.ndarray:
    yy, zz = np.meshgrid(np.arange(y0, y1, 0.1) + 0.05, np.arange(z0, z1, 0.1) + 0.05)
    return np.column_stack([np.full(yy.size, x), yy.ravel(), zz.ravel()])


def toward(n: int, direction: tuple[float, float]) -> np.ndarray:
    return np.tile(np.asarray(direction, dtype=float), (n, 1))


def test_a_missed_face_gets_a_view_d_safety_in_front_of_it_facing_it():
    missed = face(2.05, -0.5, 0.5)  # a 1 m x 1 m patch of a wall facing -x
    views = look_back_views(missed, toward(len(missed), (-1.0, 0.0)), missed, np.zeros(3))
    assert len(views) == 1
    assert views[0].position[0] == pytest.approx(1.05)
    assert abs(views[0].position[1]) <= 0.5
    assert math.cos(views[0].yaw) == pytest.approx(1.0)  # facing +x, the wall
    taken = takes_in(views[0], missed, toward(len(missed), (-1.0, 0.0)), LookBackParams())
    assert taken.mean() > 0.9


def test_a_pocket_narrower_than_d_safety_plus_clearance_is_passed_by():
    """Across a 1.5 m yard the pose 1 m out from one face is 0.5 m from the other: none is flown."""
    missed = face(2.05, -0.5, 0.5)
    across = face(0.55, -1.0, 1.0)  # the other side of the yard, seen
    seen = np.vstack([missed, across])
    facing = toward(len(missed), (-1.0, 0.0))
    assert look_back_views(missed, facing, seen, np.zeros(3)) == []
    assert candidate_poses(missed, facing, seen, LookBackParams(clearance=0.4))  # a looser clearance fits


def test_a_surface_facing_away_from_the_pose_is_not_taken_in():
    missed = face(2.05, -0.5, 0.5)
    pose = ViewPose(np.array([1.05, 0.0, 1.0]), 0.0)
    assert not takes_in(pose, missed, toward(len(missed), (1.0, 0.0)), LookBackParams()).any()


def test_too_little_is_not_worth_a_view_and_the_views_are_capped():
    small = face(2.05, 0.0, 0.2, 1.0, 1.2)  # 4 voxels
    assert look_back_views(small, toward(len(small), (-1.0, 0.0)), small, np.zeros(3)) == []
    long = face(2.05, -5.0, 5.0)  # a 10 m face: several views
    facing = toward(len(long), (-1.0, 0.0))
    assert len(look_back_views(long, facing, long, np.zeros(3))) > 3
    assert len(look_back_views(long, facing, long, np.zeros(3), LookBackParams(max_views=2))) == 2


def test_low_surfaces_are_looked_at_from_min_altitude():
    missed = face(2.05, -0.5, 0.5, 0.2, 0.4)
    views = look_back_views(missed, toward(len(missed), (-1.0, 0.0)), missed, np.zeros(3))
    assert views and all(v.position[2] == pytest.approx(0.4) for v in views)


def test_views_are_flown_nearest_first():
    poses = [ViewPose(np.array([x, 0.0, 1.0]), 0.0) for x in (5.0, 1.0, 3.0)]
    assert [p.position[0] for p in nearest_first(poses, np.zeros(3))] == [1.0, 3.0, 5.0]
