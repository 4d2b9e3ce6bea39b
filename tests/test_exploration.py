"""Exploration headings and poses against hand-worked values at the paper's α = 86°, plus invariants.

By hand: E1 spans π in n = ceil(π / 43°) = ceil(4.19) = 5 steps of 36° (6 headings, -90° ... +90°);
E2 takes m = round(360° / 86°) = round(4.19) = 4 steps of 90°.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flie_bt.planning.exploration import (
    best_index,
    e1_edge_headings,
    e1_headings,
    e2_headings,
    e3_poses,
    gain,
)
from flie_bt.planning.inspection import ViewPose

ALPHA = math.radians(86.0)
deterministic = settings(derandomize=True, max_examples=200, deadline=None)
yaws = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
fovs = st.floats(0.05, math.pi - 0.05)


def angle_diff(a, b):
    """a - b as the shortest signed angle."""
    return (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi


# --- E1 -------------------------------------------------------------------------------------------


def test_e1_at_the_paper_fov():
    np.testing.assert_allclose(np.degrees(e1_headings(0.0, ALPHA)), [-90, -54, -18, 18, 54, 90], atol=1e-9)


def test_e1_at_exactly_ninety_degrees_uses_half_fov_steps():
    np.testing.assert_allclose(np.degrees(e1_headings(0.0, math.pi / 2)), [-90, -45, 0, 45, 90], atol=1e-9)


def test_e1_step_count_ignores_rounding_noise_in_the_fov():
    # A FOV a rounding error below 90° (e.g. from a degrees conversion) still gives 4 steps, not 5.
    assert len(e1_headings(0.0, math.pi / 2 * (1 - 1e-12))) == 5
    assert len(e1_headings(0.0, math.pi / 2 * (1 - 1e-6))) == 6


def test_e1_headings_are_wrapped():
    # Looking west (yaw = π): the sweep goes from north (+π/2) through west (±π) to south (-π/2).
    out = e1_headings(math.pi, ALPHA)
    np.testing.assert_allclose(np.degrees(out), [90, 126, 162, -162, -126, -90], atol=1e-9)


def test_e1_after_an_edge_stop_looks_only_ahead_on_the_loop_s_side():
    np.testing.assert_allclose(np.degrees(e1_edge_headings(0.0, ALPHA)), [30, 60, 90], atol=1e-9)
    np.testing.assert_allclose(np.degrees(e1_edge_headings(math.pi, ALPHA)), [-150, -120, -90], atol=1e-9)


@deterministic
@given(yaw=yaws, hfov=fovs)
def test_e1_spans_the_forward_half_space_in_steps_of_at_most_half_the_fov(yaw, hfov):
    out = e1_headings(yaw, hfov)
    assert np.all((out >= -math.pi) & (out <= math.pi))
    assert angle_diff(out[0], yaw - math.pi / 2) == pytest.approx(0.0, abs=1e-9)
    assert angle_diff(out[-1], yaw + math.pi / 2) == pytest.approx(0.0, abs=1e-9)
    steps = angle_diff(out[1:], out[:-1])
    assert np.all(steps > 0)  # one counter-clockwise sweep
    assert np.all(steps <= hfov / 2 + 1e-9)
    np.testing.assert_allclose(steps, steps[0], atol=1e-9)  # equal steps
    assert steps.sum() == pytest.approx(math.pi, abs=1e-9)  # exactly ±π/2
    n = len(steps)
    assert n == 1 or math.pi / (n - 1) > hfov / 2  # the fewest such steps


# --- E2 -------------------------------------------------------------------------------------------


def test_e2_at_the_paper_fov():
    out = e2_headings(0.0, ALPHA)
    assert len(out) == 4
    np.testing.assert_allclose(np.degrees(out[[0, 2, 3]]), [90, -90, 0], atol=1e-9)
    assert abs(out[1]) == pytest.approx(math.pi)


def test_e2_rounds_to_the_nearest_count():
    assert len(e2_headings(0.0, math.radians(100.0))) == 4  # 3.6 -> 4
    assert len(e2_headings(0.0, math.radians(110.0))) == 3  # 3.27 -> 3
    assert len(e2_headings(0.0, math.radians(30.0))) == 12


@deterministic
@given(yaw=yaws, hfov=fovs)
def test_e2_is_a_full_turn_in_equal_steps(yaw, hfov):
    out = e2_headings(yaw, hfov)
    m = len(out)
    assert m == max(1, math.floor(2 * math.pi / hfov + 0.5))
    assert abs(m - 2 * math.pi / hfov) <= 0.5 + 1e-9
    assert np.all((out >= -math.pi) & (out <= math.pi))
    step = 2 * math.pi / m
    assert angle_diff(out[0], yaw + step) == pytest.approx(0.0, abs=1e-9)
    assert angle_diff(out[-1], yaw) == pytest.approx(0.0, abs=1e-9)  # back to the start: the circle closes
    if m > 2:
        np.testing.assert_allclose(angle_diff(out[1:], out[:-1]), step, atol=1e-9)
    # Every heading is distinct and they are evenly spread: the unit vectors sum to zero.
    if m > 1:
        assert abs(np.exp(1j * out).sum()) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.pi, 86.0, math.nan])
def test_headings_reject_a_bad_fov(bad):
    with pytest.raises(ValueError):
        e1_headings(0.0, bad)
    with pytest.raises(ValueError):
        e2_headings(0.0, bad)


def test_headings_reject_a_non_finite_yaw():
    with pytest.raises(ValueError):
        e1_headings(math.inf, ALPHA)


# --- E3 -------------------------------------------------------------------------------------------


def test_e3_reverses_and_turns_around():
    loop = [ViewPose([0, 0, 1], 0.0), ViewPose([1, 0, 1], math.pi / 2), ViewPose([1, 1, 1], 3.0)]
    out = e3_poses(loop)
    np.testing.assert_allclose([p.position for p in out], [[1, 1, 1], [1, 0, 1], [0, 0, 1]])
    assert out[0].yaw == pytest.approx(3.0 - math.pi)
    assert out[1].yaw == pytest.approx(-math.pi / 2)
    assert abs(out[2].yaw) == pytest.approx(math.pi)
    assert loop[0].yaw == 0.0  # the inputs are untouched
    assert e3_poses([]) == []


@deterministic
@given(
    st.lists(
        st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(0, 5), st.floats(-math.pi, math.pi)),
        max_size=20,
    )
)
def test_e3_property(raw):
    loop = [ViewPose([x, y, z], yaw) for x, y, z, yaw in raw]
    out = e3_poses(loop)
    assert len(out) == len(loop)
    for back, forth in zip(out, reversed(loop), strict=True):
        np.testing.assert_array_equal(back.position, forth.position)
        assert -math.pi <= back.yaw <= math.pi
        assert abs(angle_diff(back.yaw, forth.yaw + math.pi)) <= 1e-9
        assert abs(abs(angle_diff(back.yaw, forth.yaw)) - math.pi) <= 1e-9  # looks the opposite way


# --- gain and the best heading --------------------------------------------------------------------


def test_gain_counts_points():
    assert gain(np.zeros((17, 3))) == 17
    assert gain(np.empty((0, 3))) == 0
    assert gain(None) == 0
    assert isinstance(gain(np.zeros((2, 3))), int)
    with pytest.raises(ValueError):
        gain(np.zeros((4, 2)))


@pytest.mark.parametrize(
    ("gains", "best"),
    [
        ([0, 3, 5, 5, 1], 2),  # ties -> first
        ([0, 0, 0], None),
        ([], None),
        ([0, 1], 1),
        ([7], 0),
        (np.array([0, 2, 9, 4]), 2),
    ],
)
def test_best_index(gains, best):
    assert best_index(gains) == best


@deterministic
@given(st.lists(st.integers(0, 50), max_size=12))
def test_best_index_property(gains):
    best = best_index(gains)
    if max(gains, default=0) == 0:
        assert best is None
    else:
        assert gains[best] == max(gains)
        assert all(g < gains[best] for g in gains[:best])


def test_e3_margin_moves_each_outward_view_away_from_the_structure():
    loop = [ViewPose(np.array([0.0, y, 1.0]), 0.0) for y in (-0.4, 0.0, 0.4)]  # facing +x
    out = e3_poses(loop, margin=0.3)
    expected = [[-0.3, y, 1.0] for y in (0.4, 0.0, -0.4)]
    np.testing.assert_allclose([p.position for p in out], expected, atol=1e-12)
    assert all(abs(abs(p.yaw) - math.pi) < 1e-12 for p in out)
