"""ENU/FLU <-> NED/FRD conversions: known vectors, round trips, and matrix/Euler/quaternion agreement."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flie_bt.angles import wrap_angle
from flie_bt.backends.mavlink import enu_ned
from flie_bt.perception.camera import rotation_rpy

angle = st.floats(-math.pi, math.pi, allow_nan=False)
tilt = st.floats(-1.2, 1.2, allow_nan=False)


def test_world_vectors_swap_axes_and_flip_z():
    assert np.allclose(enu_ned.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])  # east, north, up
    assert np.allclose(enu_ned.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])


def test_body_vectors_flip_y_and_z():
    assert np.allclose(enu_ned.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    assert np.allclose(enu_ned.frd_to_flu([1.0, -2.0, -3.0]), [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("yaw_enu", "yaw_ned"),
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2), (-math.pi / 2, math.pi)],
)
def test_headings(yaw_enu, yaw_ned):
    # facing east in ENU (0) is facing east in NED (+90 deg from north); facing north is 0 in NED
    assert math.isclose(abs(wrap_angle(enu_ned.yaw_enu_to_ned(yaw_enu) - yaw_ned)), 0.0, abs_tol=1e-12)
    assert math.isclose(abs(wrap_angle(enu_ned.yaw_ned_to_enu(yaw_ned) - yaw_enu)), 0.0, abs_tol=1e-12)


def test_nose_down_pitch_is_negative_in_ned():
    # ENU/FLU ZYX: positive pitch turns the nose towards -z (down); in NED/FRD nose down is negative.
    r = rotation_rpy(0.0, 0.3, 0.0)
    nose = r @ [1.0, 0.0, 0.0]
    assert nose[2] < 0
    roll, pitch, _ = enu_ned.euler_from_rotation(enu_ned.rotation_enu_to_ned(r))
    assert math.isclose(pitch, -0.3) and math.isclose(roll, 0.0, abs_tol=1e-12)


def test_right_wing_down_is_positive_roll_in_both():
    r = rotation_rpy(0.2, 0.0, 0.0)  # FLU: +roll lifts the left (+y) side
    left = r @ [0.0, 1.0, 0.0]
    assert left[2] > 0
    roll, _, _ = enu_ned.euler_from_rotation(enu_ned.rotation_enu_to_ned(r))
    assert math.isclose(roll, 0.2)  # FRD: +roll puts the right wing down: the same motion


@settings(max_examples=200, deadline=None)
@given(tilt, tilt, angle)
def test_euler_formula_matches_the_matrices(roll, pitch, yaw):
    r_ned = enu_ned.rotation_enu_to_ned(rotation_rpy(roll, pitch, yaw))
    expected = enu_ned.euler_enu_to_ned(roll, pitch, yaw)
    got = enu_ned.euler_from_rotation(r_ned)
    assert np.allclose([wrap_angle(a - b) for a, b in zip(got, expected, strict=True)], 0.0, atol=1e-9)
    back = enu_ned.euler_ned_to_enu(*got)
    assert np.allclose(
        [wrap_angle(a - b) for a, b in zip(back, (roll, pitch, yaw), strict=True)], 0, atol=1e-9
    )


@settings(max_examples=200, deadline=None)
@given(tilt, tilt, angle)
def test_quaternion_round_trip(roll, pitch, yaw):
    q = enu_ned.attitude_quaternion_ned(roll, pitch, yaw)
    assert math.isclose(float(np.linalg.norm(q)), 1.0) and q[0] >= 0
    got = enu_ned.attitude_from_quaternion_ned(q)
    assert np.allclose(
        [wrap_angle(a - b) for a, b in zip(got, (roll, pitch, yaw), strict=True)], 0, atol=1e-9
    )
    r = enu_ned.rotation_from_quaternion(q)
    assert np.allclose(r, enu_ned.rotation_enu_to_ned(rotation_rpy(roll, pitch, yaw)), atol=1e-12)


def test_level_heading_north_is_the_identity_quaternion():
    q = enu_ned.attitude_quaternion_ned(0.0, 0.0, math.pi / 2)  # ENU yaw 90 deg = north
    assert np.allclose(q, [1.0, 0.0, 0.0, 0.0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-100, 100, allow_nan=False), min_size=3, max_size=3))
def test_vector_maps_are_involutions(v):
    assert np.allclose(enu_ned.ned_to_enu(enu_ned.enu_to_ned(v)), v)
    assert np.allclose(enu_ned.frd_to_flu(enu_ned.flu_to_frd(v)), v)
