"""planning.loop: the geometry a revisit needs (gone round the structure, back near I_q's position)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flie_bt.planning.loop import advance, closed_by_geometry, gone_round, start_loop


def circle(n: int, turns: float = 1.0, radius: float = 1.5):
    """Capture poses on a circle about the origin, facing it, from (-radius, 0), clockwise."""
    out = []
    for k in range(n + 1):
        a = math.pi - 2.0 * math.pi * turns * k / n
        p = np.array([radius * math.cos(a), radius * math.sin(a), 1.0])
        out.append((p, math.atan2(-p[1], -p[0])))
    return out


def walk(poses):
    progress = start_loop(*poses[0])
    history = [progress]
    for p, yaw in poses[1:]:
        progress = advance(progress, p, yaw)
        history.append(progress)
    return history


def test_the_heading_turned_through_sums_the_wrapped_changes_either_way_round():
    assert walk(circle(12))[-1].turned_deg == pytest.approx(360.0)
    reverse = [(p * np.array([1, -1, 1]), -yaw) for p, yaw in circle(12)]  # counter-clockwise
    assert walk(reverse)[-1].turned_deg == pytest.approx(360.0)
    assert walk(circle(12))[6].turned_deg == pytest.approx(180.0)  # half-way round


def test_half_way_round_is_not_gone_round_the_end_of_the_loop_is():
    history = walk(circle(12))
    half = history[6]
    assert half.distance == pytest.approx(3.0)
    assert not gone_round(half, 300.0, 1.5)
    assert not gone_round(half, 170.0, 1.5)  # turned enough, but on the far side
    assert gone_round(half, 170.0, 0.0)  # heading alone
    last_corner = history[10]  # 300°, 1.5 m from the start
    assert last_corner.turned_deg == pytest.approx(300.0)
    assert gone_round(last_corner, 300.0, 1.6) and not gone_round(last_corner, 300.0, 1.4)


def test_the_loop_closes_on_geometry_back_at_the_start_or_just_past_it():
    history = walk(circle(12))
    assert not any(closed_by_geometry(h, 345.0, 0.5, 1.5) for h in history[:-1])
    assert closed_by_geometry(history[-1], 345.0, 0.5, 1.5)
    assert not closed_by_geometry(history[-1], 0.0, 0.5, 1.5)  # off
    # views that straddle the start: 0.7 m before it, then 0.9 m past it
    start = start_loop(np.array([0.0, 0.0, 1.0]), 0.0)
    before = advance(start, np.array([0.0, -0.7, 1.0]), -2 * math.pi + 0.2)
    before = type(before)(before.start_xy, 0.0, -2 * math.pi + 0.1, 0.7, 1.0)  # 354° turned, approaching
    assert not closed_by_geometry(before, 345.0, 0.5, 1.5)
    past = advance(before, np.array([0.0, 0.9, 1.0]), 0.0)
    assert past.distance == pytest.approx(0.9) and past.previous_distance == pytest.approx(0.7)
    assert closed_by_geometry(past, 345.0, 0.5, 1.5)
    assert not closed_by_geometry(past, 345.0, 0.5, 0.6)  # the previous view was not near enough
