"""Convex edges of a loop: where the POI stops moving along the surface (pure functions; Inspect keeps
the :class:`EdgeTrack` between steps and stops there so E1 looks for a continuation).

On a face the nearest point advances about O_h a step; around a convex edge (a wall's end, the side of
a gap) it stays on the edge while the planner wraps around it. Only the step where it *stops* counts,
and only once the view has turned ``edge_turn_deg`` since the last edge stopped at on this level (a
wall end's second corner is the same end, ~90° after its first; the next end comes ≥ 180° later).

An edge beyond which E1 found no continuation is a dead end: the world does not change, so the same
edge met again (the next level's loop, or a restarted one) is wrapped around at once instead of swept
again (about 10 s each, a quarter of a long mission's time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.planning.exclusion import exclude_near
from flie_bt.planning.inspection import InspectionParams, ViewPose, overlaps


@dataclass(frozen=True, eq=False)
class EdgeTrack:
    """What the edge test carries from step to step.

    ``last_edge``: the capture pose of the last edge stopped at on this level; ``turned``: the view's
    net turn (rad) since; ``prev_yaw``: the previous step's capture yaw; ``prev_poi``: its horizontal
    POI; ``moving``: the POI moved along the surface at the previous step; ``last_poi``: the POI of the
    last edge stopped at; ``dead_ends``: the POIs of edges E1 found no continuation beyond.
    """

    last_edge: ViewPose | None = None
    last_poi: np.ndarray | None = None
    dead_ends: tuple[np.ndarray, ...] = ()
    turned: float = 0.0
    prev_yaw: float | None = None
    prev_poi: np.ndarray | None = None
    moving: bool = False


def resume(track: EdgeTrack, keep_edge: bool, dead_end: bool = False) -> EdgeTrack:
    """``track`` when an inspection (re)starts: the step history forgotten, the last edge kept only
    when ``keep_edge`` (re-engaged back at it, after E1 found no continuation), and remembered as a
    dead end when ``dead_end`` (E1 said so)."""
    ends = track.dead_ends
    if dead_end and track.last_poi is not None:
        ends = (*ends, track.last_poi)
    return replace(
        track,
        last_edge=track.last_edge if keep_edge else None,
        prev_yaw=None,
        prev_poi=None,
        moving=False,
        dead_ends=ends,
    )


def is_dead_end(track: EdgeTrack, poi: np.ndarray, radius: float) -> bool:
    """Is ``poi`` within ``radius`` (horizontally) of an edge E1 found no continuation beyond?"""
    point = np.asarray(poi, dtype=float).reshape(1, 3)
    return len(exclude_near(point, np.array(track.dead_ends), radius)) == 0


def turn(track: EdgeTrack, yaw: float) -> EdgeTrack:
    """``track`` after a step captured at ``yaw``: the net turn grows by the turn since the last step."""
    turned = track.turned
    if track.prev_yaw is not None:
        turned += float(wrap_angle(yaw - track.prev_yaw))
    return replace(track, turned=turned, prev_yaw=float(yaw))


def new_level(track: EdgeTrack) -> EdgeTrack:
    """``track`` when the loop climbs: no edge stopped at yet on the new level."""
    return replace(track, last_edge=None, turned=0.0)


def at_new_edge(
    track: EdgeTrack, poi: np.ndarray, capture: ViewPose, planner: InspectionParams, edge_turn_deg: float
) -> tuple[bool, EdgeTrack]:
    """Has the POI just stopped moving along the surface (a convex edge) at a new end? With the track
    after this step (the capture pose is the new last edge when it has)."""
    here = poi[:2].copy()
    prev = track.prev_poi
    track = replace(track, prev_poi=here)
    if prev is None:
        return False, track
    o_h, _ = overlaps(float(np.linalg.norm(poi - capture.position)), planner)
    stuck = float(np.linalg.norm(here - prev)) < 0.5 * o_h
    was_moving = track.moving
    track = replace(track, moving=not stuck)
    if not (stuck and was_moving):
        return False, track
    if track.last_edge is not None and abs(track.turned) < math.radians(edge_turn_deg):
        return False, track
    return True, replace(track, last_edge=capture, last_poi=np.asarray(poi, dtype=float).copy(), turned=0.0)
