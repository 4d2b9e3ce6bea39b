"""planning.edges: a loop's convex edges, where the POI stops moving along the surface."""

from __future__ import annotations

import math

import numpy as np

from flie_bt.planning.edges import EdgeTrack, at_new_edge, is_dead_end, new_level, resume, turn
from flie_bt.planning.inspection import InspectionParams, ViewPose, overlaps

PLANNER = InspectionParams()
O_H, _ = overlaps(1.0, PLANNER)  # ~0.37 m a step at the standoff


def _walk(track: EdgeTrack, pois: list[float], yaw: float = 0.0) -> tuple[list[bool], EdgeTrack]:
    """Steps along a wall at x = 0 seen from x = -1, the POI at each y of ``pois``."""
    found = []
    for y in pois:
        capture = ViewPose(np.array([-1.0, y, 1.0]), yaw)
        track = turn(track, yaw)
        edge, track = at_new_edge(track, np.array([0.0, y, 1.0]), capture, PLANNER, 135.0)
        found.append(edge)
    return found, track


def test_the_edge_is_the_step_where_a_moving_poi_stops():
    along = [i * O_H for i in range(4)]
    found, track = _walk(EdgeTrack(), [*along, along[-1], along[-1]])
    assert found == [False, False, False, False, True, False]  # stops once; then it is still
    assert track.last_edge is not None and track.last_edge.position[1] == along[-1]
    assert track.turned == 0.0 and not track.moving


def test_a_poi_that_never_moved_is_no_edge():
    found, _ = _walk(EdgeTrack(), [0.0, 0.0, 0.1])
    assert found == [False, False, False]


def test_a_second_edge_counts_only_after_the_view_turned_edge_turn_deg():
    along = [0.0, O_H, 2 * O_H, 2 * O_H]
    _, track = _walk(EdgeTrack(), along)
    # the wall end's second corner, 90° on: the same end
    found, track = _walk(track, [2 * O_H + 1.0, 2 * O_H + 1.0 + O_H, 2 * O_H + 1.0 + O_H], yaw=math.pi / 2)
    assert found == [False, False, False]
    assert track.turned == math.pi / 2
    # the far end, another 90° on: 180° since the first
    found, _ = _walk(track, [5.0, 5.0 + O_H, 5.0 + O_H], yaw=math.pi)
    assert found == [False, False, True]


def test_resume_forgets_the_steps_and_keeps_the_edge_only_when_asked():
    _, track = _walk(EdgeTrack(), [0.0, O_H, O_H])
    assert track.last_edge is not None and track.prev_yaw == 0.0
    kept = resume(track, keep_edge=True)
    assert kept.last_edge is track.last_edge
    assert (kept.prev_poi, kept.prev_yaw, kept.moving) == (None, None, False)
    assert resume(track, keep_edge=False).last_edge is None
    turned = turn(turn(track, 0.5), 1.0)
    assert turned.turned == 1.0
    assert resume(turned, keep_edge=False).turned == 1.0  # the net turn survives a resume
    climbed = new_level(turned)
    assert climbed.last_edge is None and climbed.turned == 0.0 and climbed.prev_yaw == 1.0


def test_a_dead_end_is_remembered_on_every_level_and_restart_once_e1_said_so():
    _, track = _walk(EdgeTrack(), [0.0, O_H, 2 * O_H, 2 * O_H])
    assert track.last_poi is not None and track.last_poi[1] == 2 * O_H
    assert resume(track, keep_edge=True).dead_ends == ()  # back at it, E1 did not say: not yet
    ended = resume(track, keep_edge=True, dead_end=True)
    assert len(ended.dead_ends) == 1
    edge = np.array([0.0, 2 * O_H, 2.5])  # the same edge seen from the next level
    assert is_dead_end(ended, edge, 0.3) and not is_dead_end(ended, edge + np.array([0.0, 0.4, 0.0]), 0.3)
    later = resume(new_level(ended), keep_edge=False)
    assert is_dead_end(later, edge, 0.3)  # climbs and restarts keep it: the world does not change
    assert not is_dead_end(EdgeTrack(), edge, 0.3)
