"""Shared declarations: the feedback format, and one meaning per parameter name."""

from __future__ import annotations

import numpy as np

from flie_bt.behaviours import BEHAVIOURS
from flie_bt.behaviours.common import fmt_xyz


def test_fmt_and_shared_names_mean_the_same_everywhere():
    assert fmt_xyz(np.array([1, 2, 3])) == "(1.00, 2.00, 3.00)"
    seen = {}
    for cls in BEHAVIOURS.values():
        for p in cls.PARAMETERS:
            if p.name in seen:
                other = seen[p.name]
                assert (p.type, p.unit) == (other.type, other.unit), p.name
            seen[p.name] = p
