"""One angle wrap for the whole package (a pure leaf: numpy only, importable from every layer).

Values already in [-π, π] come back unchanged, bit for bit (so ±π stay ±π and a wrapped heading wrapped
again is the same float); the rest go to [-π, π). NaN passes through.
"""

from __future__ import annotations

import math

import numpy as np

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """``angle`` (radians, scalar or array) wrapped to [-π, π]; in-range values are returned unchanged."""
    if np.ndim(angle) == 0:
        a = float(angle)
        if -math.pi <= a <= math.pi or math.isnan(a):
            return a
        return (a + math.pi) % _TWO_PI - math.pi
    a = np.asarray(angle, dtype=float)
    return np.where((a >= -math.pi) & (a <= math.pi), a, np.mod(a + math.pi, _TWO_PI) - math.pi)
