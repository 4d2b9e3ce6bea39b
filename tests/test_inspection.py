"""The inspection planner against numbers worked by hand from the paper's table 1, plus invariants.

Hand values (α = 86°, β = 57°, γ_h = 0.8, γ_v = 0.5, d_safety = 1 m):
tan(43°) = 0.932515086, tan(28.5°) = 0.542955700, so at d = 1 m
O_h = 2 · 0.932515 · 1 · 0.2 = 0.373006 m and O_v = 2 · 0.542956 · 1 · 0.5 = 0.542956 m; both scale with d.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from flie_bt.planning.inspection import (
    DegenerateGeometry,
    InspectionParams,
    ViewFrame,
    ViewPose,
    inspection_finished,
    next_view_pose,
    overlaps,
    view_frame,
)

PAPER = InspectionParams()
O_H_1M = 0.373006  # O_h at d = 1 m, by hand
O_V_1M = 0.542956  # O_v at d = 1 m, by hand

deterministic = settings(derandomize=True, max_examples=200, deadline=None)
coordinate = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate, coordinate).map(np.array)
params = st.builds(
    InspectionParams,
    hfov_deg=st.floats(10.0, 170.0),
    vfov_deg=st.floats(10.0, 170.0),
    gamma_h=st.floats(0.0, 1.0),
    gamma_v=st.floats(0.0, 1.0),
    d_safety=st.floats(0.1, 5.0),
    climb=st.sampled_from([1.0, -1.0]),
)


def v(*xyz: float) -> np.ndarray:
    return np.array(xyz, dtype=float)


# --- overlaps -------------------------------------------------------------------------------------


def test_overlaps_match_the_paper_table_at_one_metre():
    o_h, o_v = overlaps(1.0, PAPER)
    assert o_h == pytest.approx(O_H_1M, abs=1e-6)
    assert o_v == pytest.approx(O_V_1M, abs=1e-6)
    assert round(o_h, 3) == 0.373 and round(o_v, 3) == 0.543


def test_overlaps_scale_linearly_with_distance():
    o_h, o_v = overlaps(2.5, PAPER)
    assert o_h == pytest.approx(2.5 * O_H_1M, abs=1e-6)
    assert o_v == pytest.approx(2.5 * O_V_1M, abs=1e-6)
    assert overlaps(0.0, PAPER) == (0.0, 0.0)


def test_overlap_fractions_at_their_limits():
    # γ = 1: the next view is the same view, no motion; γ = 0: move by the whole footprint 2 tan(fov/2) d.
    assert overlaps(1.0, InspectionParams(gamma_h=1.0, gamma_v=1.0)) == (0.0, 0.0)
    o_h, o_v = overlaps(1.0, InspectionParams(gamma_h=0.0, gamma_v=0.0))
    assert o_h == pytest.approx(2 * 0.932515086, abs=1e-8)
    assert o_v == pytest.approx(2 * 0.542955700, abs=1e-8)
    o_h, _ = overlaps(1.0, InspectionParams(hfov_deg=90.0, gamma_h=0.5))  # tan 45° = 1
    assert o_h == pytest.approx(1.0)


@pytest.mark.parametrize("distance", [-0.1, math.nan, math.inf])
def test_overlaps_reject_bad_distances(distance):
    with pytest.raises(ValueError):
        overlaps(distance, PAPER)


# --- parameters and value types -------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        {"hfov_deg": 0.0},
        {"hfov_deg": 180.0},
        {"vfov_deg": -5.0},
        {"gamma_h": 1.5},
        {"gamma_v": -0.1},
        {"d_safety": 0.0},
        {"d_safety": math.inf},
        {"climb": 0.0},
        {"climb": 2.0},
    ],
)
def test_params_reject_nonsense(bad):
    with pytest.raises(ValueError):
        InspectionParams(**bad)


def test_view_pose_copies_and_freezes_its_position():
    source = v(1, 2, 3)
    pose = ViewPose(source, 0.5)
    source[0] = 99.0
    assert pose.position[0] == 1.0
    with pytest.raises(ValueError):
        pose.position[0] = 5.0
    assert pose == ViewPose([1, 2, 3], 0.5)
    assert pose != ViewPose([1, 2, 3], 0.6)
    with pytest.raises(ValueError):
        ViewPose(v(1, 2), 0.0)


def test_view_frame_as_matrix_is_a_rotation():
    frame = view_frame(v(0, 0, 0), v(1, 2, 0.5))
    rotation = frame.as_matrix()
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    assert isinstance(frame, ViewFrame)


# --- view frame: worked cases ---------------------------------------------------------------------


def test_level_view_frame_is_forward_left_up():
    frame = view_frame(v(0, 0, 1), v(2, 0, 1))
    np.testing.assert_allclose(frame.vx, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(frame.vy, [0, 1, 0], atol=1e-12)  # n_z × v_x: to the left
    np.testing.assert_allclose(frame.vz, [0, 0, 1], atol=1e-12)  # up, not the paper's printed down


def test_paper_printed_vertical_vector_is_our_vz_negated():
    # The paper prints v_z = v_y × v_x; it points down for a level view. We use v_x × v_y = -(v_y × v_x).
    frame = view_frame(v(0, 0, 1), v(1, 1, 1.3))
    np.testing.assert_allclose(np.cross(frame.vy, frame.vx), -frame.vz, atol=1e-12)
    assert np.cross(frame.vy, frame.vx)[2] < 0


def test_view_frame_with_a_vertical_component_normalises_vy():
    # p = 0, p_poi = (3, 0, 4): d = 5, v_x = (0.6, 0, 0.8); n_z × v_x = (0, 0.6, 0) -> v_y = (0, 1, 0);
    # v_z = v_x × v_y = (-0.8, 0, 0.6).
    frame = view_frame(v(0, 0, 0), v(3, 0, 4))
    np.testing.assert_allclose(frame.vx, [0.6, 0, 0.8], atol=1e-12)
    np.testing.assert_allclose(frame.vy, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(frame.vz, [-0.8, 0, 0.6], atol=1e-12)


# --- next view pose: worked cases -----------------------------------------------------------------


def test_next_pose_level_view_along_x():
    # p = (0, 0, 1), p_poi = (2, 0, 1): d = 2, O_h = 2 · 0.373006, d - d_safety = 1.
    pose = next_view_pose(v(0, 0, 1), v(2, 0, 1), PAPER)
    np.testing.assert_allclose(pose.position, [1.0, 2 * O_H_1M, 1.0], atol=1e-6)
    assert pose.yaw == pytest.approx(0.0, abs=1e-12)


def test_next_pose_climbs_by_ov_when_the_scene_was_visited():
    pose = next_view_pose(v(0, 0, 1), v(2, 0, 1), PAPER, visited_scene=True)
    np.testing.assert_allclose(pose.position, [1.0, 2 * O_H_1M, 1.0 + 2 * O_V_1M], atol=1e-6)
    # climb = -1 is the paper's printed sign: the vertical step goes down.
    pose = next_view_pose(v(0, 0, 1), v(2, 0, 1), InspectionParams(climb=-1.0), visited_scene=True)
    np.testing.assert_allclose(pose.position, [1.0, 2 * O_H_1M, 1.0 - 2 * O_V_1M], atol=1e-6)


def test_next_pose_looking_north():
    # p = (1, 1, 2), p_poi = (1, 3, 2): v_x = +y, v_y = n_z × v_x = -x, yaw = π/2.
    pose = next_view_pose(v(1, 1, 2), v(1, 3, 2), PAPER)
    np.testing.assert_allclose(pose.position, [1.0 - 2 * O_H_1M, 2.0, 2.0], atol=1e-6)
    assert pose.yaw == pytest.approx(math.pi / 2)


def test_next_pose_with_a_poi_below_the_horizon_of_the_view():
    # p = 0, p_poi = (3, 0, 4): d = 5, v_x = (0.6, 0, 0.8), v_y = (0, 1, 0), v_z = (-0.8, 0, 0.6);
    # O_h = 5 · 0.373006 = 1.865030, O_v = 5 · 0.542956 = 2.714778, d - d_safety = 4.
    pose = next_view_pose(v(0, 0, 0), v(3, 0, 4), PAPER)
    np.testing.assert_allclose(pose.position, [2.4, 1.865030, 3.2], atol=1e-5)
    assert pose.yaw == pytest.approx(0.0, abs=1e-12)
    pose = next_view_pose(v(0, 0, 0), v(3, 0, 4), PAPER, visited_scene=True)
    np.testing.assert_allclose(
        pose.position, [2.4 - 0.8 * 2.714778, 1.865030, 3.2 + 0.6 * 2.714778], atol=1e-5
    )
    # level: the standoff correction's horizontal part only; the climb is the same
    np.testing.assert_allclose(
        next_view_pose(v(0, 0, 0), v(3, 0, 4), PAPER, level=True).position, [2.4, 1.865030, 0.0]
    )
    pose = next_view_pose(v(0, 0, 0), v(3, 0, 4), PAPER, visited_scene=True, level=True)
    np.testing.assert_allclose(pose.position, [2.4 - 0.8 * 2.714778, 1.865030, 0.6 * 2.714778], atol=1e-5)


def test_next_pose_backs_off_when_too_close():
    # At d = 0.5 < d_safety the standoff term moves the MAV away from the POI by 0.5 m.
    pose = next_view_pose(v(0, 0, 1), v(0.5, 0, 1), InspectionParams(gamma_h=1.0))
    np.testing.assert_allclose(pose.position, [-0.5, 0, 1], atol=1e-12)


def test_next_pose_accepts_lists_and_int_arrays():
    pose = next_view_pose([0, 0, 1], np.array([2, 0, 1]), PAPER)
    np.testing.assert_allclose(pose.position, [1.0, 2 * O_H_1M, 1.0], atol=1e-6)


# --- degenerate cases -----------------------------------------------------------------------------


def test_poi_at_the_position_raises():
    with pytest.raises(DegenerateGeometry):
        view_frame(v(1, 2, 3), v(1, 2, 3))
    with pytest.raises(DegenerateGeometry):
        next_view_pose(v(1, 2, 3), v(1, 2, 3), PAPER)
    assert issubclass(DegenerateGeometry, ValueError)


@pytest.mark.parametrize("bad", [v(math.nan, 0, 0), v(0, math.inf, 0)])
def test_non_finite_input_raises(bad):
    with pytest.raises(ValueError):
        next_view_pose(v(0, 0, 0), bad, PAPER)
    with pytest.raises(ValueError):
        next_view_pose(bad, v(1, 0, 0), PAPER)


def test_wrong_shapes_raise():
    with pytest.raises(ValueError):
        view_frame(v(0, 0), v(1, 0, 0))


def test_poi_straight_above_uses_the_fallback_yaw():
    # v_x = +z; v_y = left of the fallback heading π/2 = -x; v_z = v_x × v_y = -y (the camera's up is back).
    frame = view_frame(v(0, 0, 0), v(0, 0, 2), fallback_yaw=math.pi / 2)
    np.testing.assert_allclose(frame.vx, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(frame.vy, [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(frame.vz, [0, -1, 0], atol=1e-12)
    pose = next_view_pose(v(0, 0, 0), v(0, 0, 2), PAPER, fallback_yaw=math.pi / 2)
    np.testing.assert_allclose(pose.position, [-2 * O_H_1M, 0, 1], atol=1e-6)  # standoff held along v_x
    assert pose.yaw == pytest.approx(math.pi / 2)


def test_poi_straight_below_uses_the_fallback_yaw():
    frame = view_frame(v(0, 0, 3), v(0, 0, 1), fallback_yaw=0.0)
    np.testing.assert_allclose(frame.vx, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(frame.vy, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(frame.vz, [1, 0, 0], atol=1e-12)
    pose = next_view_pose(v(0, 0, 3), v(0, 0, 1), PAPER, fallback_yaw=0.0)
    assert pose.position[2] == pytest.approx(2.0)  # d = 2 -> 1 m down to the standoff


def test_fallback_yaw_is_wrapped():
    pose = next_view_pose(v(0, 0, 0), v(0, 0, 2), PAPER, fallback_yaw=3 * math.pi + 0.25)
    assert pose.yaw == pytest.approx(-math.pi + 0.25)


@pytest.mark.parametrize("fallback", [0.0, 1.0, -2.5, math.pi])
def test_fallback_is_the_limit_of_a_nearly_vertical_view(fallback):
    # A POI a hair off the vertical, towards the heading `fallback`, gives (nearly) the fallback frame.
    eps = 1e-7
    near = view_frame(v(0, 0, 0), v(eps * math.cos(fallback), eps * math.sin(fallback), 2.0))
    exact = view_frame(v(0, 0, 0), v(0, 0, 2.0), fallback_yaw=fallback)
    np.testing.assert_allclose(near.as_matrix(), exact.as_matrix(), atol=1e-6)


# --- end of inspection ----------------------------------------------------------------------------


def test_inspection_finished_compares_the_highest_point_with_the_next_altitude():
    cloud = np.array([[1.0, 0.0, 0.5], [1.0, 0.2, 1.9], [1.1, 0.0, 1.2]])
    assert inspection_finished(cloud, 2.0)
    assert not inspection_finished(cloud, 1.9)  # a point at the next altitude: not done
    assert not inspection_finished(cloud, 1.5)


def test_empty_cloud_is_finished():
    assert inspection_finished(np.empty((0, 3)), 1.0)
    assert inspection_finished(np.empty(0), 1.0)
    assert inspection_finished([], -5.0)


def test_inspection_finished_rejects_wrong_shapes():
    with pytest.raises(ValueError):
        inspection_finished(np.ones((4, 2)), 1.0)


# --- properties -----------------------------------------------------------------------------------


@deterministic
@given(position=point, poi=point, fallback=st.floats(-10, 10))
def test_view_frame_is_orthonormal_right_handed_and_up_pointing(position, poi, fallback):
    assume(np.linalg.norm(poi - position) > 1e-6)
    frame = view_frame(position, poi, fallback)
    rotation = frame.as_matrix()
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.cross(frame.vx, frame.vy), frame.vz, atol=1e-9)
    np.testing.assert_allclose(position + np.linalg.norm(poi - position) * frame.vx, poi, atol=1e-9)
    assert frame.vy[2] == 0.0  # v_y is horizontal: the sideways step never changes altitude
    assert frame.vz[2] >= 0.0  # up-pointing
    assert frame.vz[2] == pytest.approx(math.hypot(frame.vx[0], frame.vx[1]), abs=1e-9)


@deterministic
@given(position=point, poi=point, p=params, visited=st.booleans(), fallback=st.floats(-10, 10))
def test_yaw_is_wrapped_and_looks_at_the_poi(position, poi, p, visited, fallback):
    assume(np.linalg.norm(poi - position) > 1e-6)
    pose = next_view_pose(position, poi, p, visited_scene=visited, fallback_yaw=fallback)
    assert -math.pi <= pose.yaw <= math.pi
    horizontal = (poi - position)[:2]
    if np.linalg.norm(horizontal) > 1e-6:
        heading = np.array([math.cos(pose.yaw), math.sin(pose.yaw)])
        assert heading @ horizontal == pytest.approx(np.linalg.norm(horizontal), rel=1e-9, abs=1e-9)


@deterministic
@given(position=point, poi=point, p=params)
def test_without_sideways_step_the_standoff_becomes_d_safety(position, poi, p):
    assume(np.linalg.norm(poi - position) > 1e-6)
    p = InspectionParams(p.hfov_deg, p.vfov_deg, 1.0, p.gamma_v, p.d_safety, p.climb)  # O_h = 0
    pose = next_view_pose(position, poi, p)
    assert np.linalg.norm(poi - pose.position) == pytest.approx(p.d_safety, rel=1e-9, abs=1e-9)


@deterministic
@given(position=point, poi=point, p=params, visited=st.booleans())
def test_distance_to_the_old_poi_after_any_step(position, poi, p, visited):
    # The three steps are orthogonal: ||p_poi - p+|| = hypot(d_safety, O_h[, O_v]).
    d = float(np.linalg.norm(poi - position))
    assume(d > 1e-6)
    o_h, o_v = overlaps(d, p)
    pose = next_view_pose(position, poi, p, visited_scene=visited)
    expected = math.hypot(p.d_safety, o_h, o_v if visited else 0.0)
    assert np.linalg.norm(poi - pose.position) == pytest.approx(expected, rel=1e-9, abs=1e-9)


@deterministic
@given(position=point, poi=point, p=params)
def test_the_vertical_step_climbs_by_ov_times_the_horizontal_view(position, poi, p):
    assume(np.linalg.norm(poi - position) > 1e-6)
    frame = view_frame(position, poi)
    level = next_view_pose(position, poi, p)
    climbed = next_view_pose(position, poi, p, visited_scene=True)
    _, o_v = overlaps(float(np.linalg.norm(poi - position)), p)
    np.testing.assert_allclose(climbed.position - level.position, p.climb * o_v * frame.vz, atol=1e-9)
    assert climbed.yaw == level.yaw
