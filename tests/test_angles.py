"""The one angle wrap: by hand, arrays, in-range values (±π included) unchanged, the direction kept."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flie_bt.angles import wrap_angle

deterministic = settings(derandomize=True, max_examples=200, deadline=None)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, -math.pi),
        (1.5 * math.pi, -0.5 * math.pi),
        (-1.5 * math.pi, 0.5 * math.pi),
        (2 * math.pi, 0.0),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
    ],
)
def test_wrap_angle_by_hand(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert isinstance(wrap_angle(angle), float)


def test_wrap_angle_arrays_and_in_range_values_unchanged():
    angles = np.array([0.3, -2.0, 4.0, -4.0, math.pi])
    out = wrap_angle(angles)
    assert isinstance(out, np.ndarray)
    np.testing.assert_allclose(out, [0.3, -2.0, 4.0 - 2 * math.pi, -4.0 + 2 * math.pi, math.pi], atol=1e-12)
    assert out[0] == 0.3 and out[4] == math.pi  # exactly unchanged


@deterministic
@given(angle=st.floats(-1e4, 1e4))
def test_wrap_angle_stays_in_range_and_keeps_the_direction(angle):
    out = wrap_angle(angle)
    assert -math.pi <= out <= math.pi
    assert math.cos(out) == pytest.approx(math.cos(angle), abs=1e-9)
    assert math.sin(out) == pytest.approx(math.sin(angle), abs=1e-9)
    assert wrap_angle(out) == out


def test_wrap_angle_passes_nan_through():
    assert math.isnan(wrap_angle(math.nan))
