"""planning.standoff: the next view pose keeps d_safety from the seen obstacles P_c misses (a concave
corner's next wing), and crosses the mouth of a yard too narrow to hold the standoff in."""

import math

import numpy as np
import pytest

from flie_bt.planning.standoff import clearance, corner_turn, hold_standoff, pass_narrow_gap

D = 1.0


def wall(x0, y0, x1, y1, z=(0.3, 2.0), spacing=0.1):
    """Points on a vertical wall segment from (x0, y0) to (x1, y1)."""
    n = max(2, round(float(np.hypot(x1 - x0, y1 - y0)) / spacing) + 1)
    t = np.linspace(0.0, 1.0, n)
    zs = np.arange(z[0], z[1] + 1e-9, spacing)
    xy = np.stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)], axis=1)
    return np.array([[x, y, zz] for x, y in xy for zz in zs])


def voxels(points, size=0.1):
    """The occupied voxel centres a seen-space map holds for ``points``."""
    return np.unique((np.floor(points / size) + 0.5) * size, axis=0)


def test_a_flat_face_alone_gives_the_paper_correction_unchanged():
    face = wall(-3, 0, 3, 0)
    target = np.array([0.2, 1.3, 1.0])
    alone = hold_standoff(target, face, D)
    assert alone.position[1] == pytest.approx(1.0, abs=1e-9) and alone.position[0] == pytest.approx(0.2)
    # the map's voxels of the same face are no nearer than P_c by a voxel: nothing changes
    same = hold_standoff(target, face, D, voxels(face))
    assert np.allclose(same.position, alone.position)
    # both corrected from P_c's point straight ahead: no turn
    assert same.decided_by == pytest.approx([0.2, 0.0, 1.0], abs=0.06)
    assert corner_turn(same, math.radians(-90.0), 60.0) is None


def test_a_concave_corner_keeps_d_safety_from_the_wing_the_crop_misses():
    wing_a = wall(-4, 0, 0, 0)  # P_c: the face being followed (y = 0, the vehicle at y > 0)
    wing_b = wall(0, 0, 0, 4)  # the next wing (x = 0): in the seen-space map only
    seen = voxels(np.vstack([wing_a, wing_b]))
    target = np.array([-0.4, 1.0, 1.0])  # the paper's step along wing A, 0.4 m from wing B
    assert clearance(hold_standoff(target, wing_a, D).position, wing_a, seen) < 0.5  # P_c alone: too close
    held = hold_standoff(target, wing_a, D, seen)
    assert clearance(held.position, wing_a, seen) >= D - 0.1  # d_safety from both walls (within a voxel)
    assert held.position[:2] == pytest.approx([-1.0, 1.0], abs=0.1)
    assert held.position[2] == target[2]
    assert held.decided_by is not None and abs(held.decided_by[0]) <= 0.1  # wing B decided the pose
    # the view faced wing A (-y); wing B lies 90° off it, at +x: the view turns to face it
    assert corner_turn(held, math.radians(-90.0), 60.0) == pytest.approx(0.0, abs=math.radians(10.0))


def test_a_corner_both_walls_of_which_are_in_p_c_turns_the_view_to_the_next_wing():
    cloud = np.vstack([wall(-4, 0, 0, 0), wall(0, 0, 0, 4)])  # both wings in the frame's crop
    held = hold_standoff(np.array([-0.6, 1.0, 1.0]), cloud, D)  # the step along A, 0.6 m from B
    assert held.position[:2] == pytest.approx([-1.0, 1.0], abs=0.02)  # pushed back off wing B
    assert corner_turn(held, math.radians(-90.0), 60.0) == pytest.approx(0.0, abs=1e-6)


def test_wrapping_round_a_convex_edge_keeps_the_view_on_the_edge():
    face = wall(-4, 0, 0, 0)  # wing A ends at x = 0: a convex edge
    o_h = 2.0 * math.tan(math.radians(43.0)) * D * 0.2  # the paper's overlap step at d = 1 m
    held = hold_standoff(np.array([o_h, 1.0, 1.0]), face, D)  # the step past the edge
    assert clearance(held.position, face) == pytest.approx(D, abs=1e-6)  # pulled in to the edge
    assert corner_turn(held, math.radians(-90.0), 60.0) is None  # ~20° off: no turn


def test_a_narrow_yard_is_crossed_at_its_mouth_not_entered():
    # a U opening to +y: arms x = 0 and x = 1.2 (inner faces) from y = 0 to 2, base y = 0
    arm_1, arm_2, base = wall(0, 0, 0, 2), wall(1.2, 0, 1.2, 2), wall(0, 0, 1.2, 0)
    ends = np.vstack([wall(-0.6, 2, 0, 2), wall(1.2, 2, 1.8, 2)])  # the arms' end faces
    structure = np.vstack([arm_1, arm_2, base, ends])
    seen = voxels(structure)
    here = np.array([0.5, 2.9, 1.0])  # wrapping around arm 1's end, about d_safety from it
    into = np.array([0.8, 2.0, 1.0])  # where the wrap's step leads: into the 1.2 m yard
    assert clearance(hold_standoff(into, structure, D, seen).position, structure, seen) < D - 0.15
    step = pass_narrow_gap(here, into, structure, D, seen, tolerance=0.15).position
    assert clearance(step, structure, seen) >= D - 0.15
    assert step[1] > 2.0 + 0.8  # outside the yard: across its mouth
    assert step[0] > here[0]  # onwards, towards the second arm


def test_without_seen_obstacles_the_narrow_gap_pass_is_the_plain_correction():
    face = wall(-3, 0, 3, 0)
    here, target = np.array([0.0, 1.0, 1.0]), np.array([0.8, 1.2, 1.0])
    got = pass_narrow_gap(here, target, face, D, None, 0.15)
    assert np.allclose(got.position, hold_standoff(target, face, D).position)


def test_when_no_turn_keeps_the_standoff_the_held_target_is_returned():
    # a vehicle in a 1.0 m slot: nowhere keeps 0.85 m from both sides
    sides = np.vstack([wall(-0.5, -3, -0.5, 3), wall(0.5, -3, 0.5, 3)])
    seen = voxels(sides)
    here, target = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.8, 1.0])
    got = pass_narrow_gap(here, target, sides, D, seen, tolerance=0.15)
    assert np.allclose(got.position, hold_standoff(target, sides, D).position)  # P_c alone, as without a map


def test_a_passage_narrower_than_two_standoffs_is_flown_through_midway():
    # the face followed (y = 0, the vehicle at y > 0) and a neighbour's wall 1.7 m off it, along the
    # step's way: nowhere keeps d_safety from both, and no turn of the step does either
    face, neighbour = wall(-4, 0, 4, 0), wall(-2, 1.7, 2, 1.7)
    seen = voxels(np.vstack([face, neighbour]))
    here, target = np.array([-0.3, 0.85, 1.0]), np.array([0.3, 0.85, 1.0])
    without = pass_narrow_gap(here, target, face, D, seen, tolerance=0.15)
    assert clearance(without.position, face, seen) < 0.8  # P_c alone: d_safety off the face, near the wall
    got = pass_narrow_gap(here, target, face, D, seen, tolerance=0.15, min_standoff=0.7).position
    assert got[0] == pytest.approx(0.3, abs=0.05)  # onwards along the face, as the step leads
    assert got[1] == pytest.approx(0.85, abs=0.1)  # midway: the same from both sides
    assert clearance(got, face, seen) >= 0.7
    # a passage narrower than twice the floor is not entered that way
    tight = voxels(np.vstack([face, wall(-2, 1.2, 2, 1.2)]))
    here, target = np.array([-0.3, 0.6, 1.0]), np.array([0.3, 0.6, 1.0])
    floor = pass_narrow_gap(here, target, face, D, tight, 0.15, 90.0, 0.7)
    assert np.allclose(floor.position, hold_standoff(target, face, D).position)


def test_a_turned_step_the_standoff_pulls_back_behind_the_vehicle_is_not_taken():
    # a neighbour's corner 1.7 m off the face, just ahead: turning the step away from it and holding the
    # standoff lands behind the vehicle (before the fix, the loop rocked there until the time limit)
    face = wall(-4, 0, 4, 0)
    seen = voxels(np.vstack([face, wall(0.2, 1.7, 3, 1.7), wall(0.2, 1.7, 0.2, 3)]))
    here, target = np.array([-0.1, 1.0, 1.0]), np.array([0.4, 1.0, 1.0])
    got = pass_narrow_gap(here, target, face, D, seen, 0.15, 90.0, 0.7).position
    assert got[0] > here[0] + 0.25  # onwards, at least half the step
    assert clearance(got, face, seen) >= 0.7
