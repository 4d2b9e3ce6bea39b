"""Levels of an inspection: where the lowest loop flies, and when the last loop is done (pure functions).

Algorithm 1 ends the inspection when the highest point of P_c is below the next commanded altitude. Judged
on every frame, that ends the inspection of a structure lower than the flight altitude on its first
view (nothing of P_c is above the current altitude), and it ended the mock-up's second loop on its first
frame. Here the test is judged once per loop, when the loop is complete (the revisit), on what the
loop's frames saw of the structure (:class:`LevelState`).

Does the structure continue above what was seen? A frame whose P_c reaches within ``top_margin_deg`` of
the view's top edge may be cut off there. The loop counts such frames; the structure continues above
when at least ``top_fraction`` of the loop's frames were cut off. One frame is not evidence for a whole
level: a view near a corner or a notch sees some top edge from close by, at a steep angle, while
everywhere else the loop saw the top with free space above it (the mock-up's second loop, flown at
1.27 m round its 1.5 m top, climbed once more on "some frame reached the top edge"). A run of
``top_run`` frames in a row is: a taller part of what the loop goes round (a tower in a cluster with a
low block, whose loop is mostly round the block: held-out gen926 left the tower's upper 1 m unseen).

The foot of the structure: from altitude h at standoff d the view reaches down to h - d·tan(β/2). At the
1.0 m take-off altitude and d = 1 m that is 0.46 m: the lowest ~0.45 m of every face was never seen
(issue 13: a 1.2 m body, side coverage 0.73). :func:`foot_altitude` is the altitude of a lowest level
whose view, with a margin below its bottom edge, reaches down to ``foot_height`` (the filter's ground
mask: P_c has nothing lower), so side coverage does not depend on the take-off altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LevelState:
    """What the frames of the loop in progress saw of the structure (world z in metres).

    ``top_z``: the highest point seen; ``cut_off``: frames whose P_c reached the top edge of the view;
    ``steps``: frames observed; ``run``: cut-off frames in a row up to the last one; ``longest_run``:
    the most in a row.
    """

    top_z: float = -math.inf
    cut_off: int = 0
    steps: int = 0
    run: int = 0
    longest_run: int = 0


def reaches_top(cloud: np.ndarray, position: np.ndarray, vfov_deg: float, top_margin_deg: float) -> bool:
    """Does ``cloud`` reach within ``top_margin_deg`` of the (level) view's top edge?

    With γ_v = 0.5 the next level, O_v = d·tan(β/2) higher, is exactly the top of the view, so without
    this a face seen square-on would end the inspection on its first climb. ``top_margin_deg`` 0 = never.
    """
    points = np.asarray(cloud, dtype=float).reshape(-1, 3)
    if top_margin_deg <= 0 or len(points) == 0:
        return False
    offset = points - np.asarray(position, dtype=float)
    elevation = np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1]))
    return bool(np.any(elevation >= math.radians(vfov_deg / 2.0 - top_margin_deg)))


def observe(
    state: LevelState, cloud: np.ndarray, position: np.ndarray, vfov_deg: float, top_margin_deg: float
) -> LevelState:
    """``state`` after one more frame of the loop: ``cloud`` (the structure's P_c) seen from ``position``."""
    points = np.asarray(cloud, dtype=float).reshape(-1, 3)
    top = float(points[:, 2].max()) if len(points) else -math.inf
    cut = reaches_top(points, position, vfov_deg, top_margin_deg)
    run = state.run + 1 if cut else 0
    return LevelState(
        top_z=max(state.top_z, top),
        cut_off=state.cut_off + int(cut),
        steps=state.steps + 1,
        run=run,
        longest_run=max(state.longest_run, run),
    )


def level_finished(
    state: LevelState, next_altitude: float, top_fraction: float = 0.5, top_run: int = 0
) -> bool:
    """Is the completed loop the last one? Nothing it saw is at or above ``next_altitude``, fewer than
    ``top_fraction`` of its frames were cut off by the top of the view, and fewer than ``top_run`` in a
    row (0 = no run counts)."""
    continues = state.steps > 0 and state.cut_off >= top_fraction * state.steps
    continues |= top_run > 0 and state.longest_run >= top_run
    return state.top_z < float(next_altitude) and not continues


def foot_altitude(foot_height: float, d_safety: float, vfov_deg: float, margin_deg: float) -> float:
    """The altitude (m) from which the view at ``d_safety`` reaches down to ``foot_height``.

    The bottom edge is taken ``margin_deg`` inside the view (the rows at its very edge are few and
    noisy): h = foot_height + d_safety·tan(β/2 - margin).
    """
    half = math.radians(vfov_deg / 2.0 - margin_deg)
    if not half > 0.0:
        raise ValueError(f"margin_deg {margin_deg!r} leaves nothing of the {vfov_deg!r}° view below centre")
    return float(foot_height) + float(d_safety) * math.tan(half)


def inside_loop(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Which ``points`` lie, seen from above, inside the closed path of the base loop's ``loop`` positions
    (non-zero winding, so a loop that doubles back on itself at a corner still counts as once round).

    The base loop goes round its structure at the standoff; what a higher loop met outside it is a
    neighbour the loop took in on the way (issue 13: a T 1.7 m beside a hall joined the hall's second
    loop at 1.2 m), whose foot no loop has seen. Fewer than three positions enclose nothing: all inside.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)[:, :2]
    ring = np.asarray(loop, dtype=float).reshape(-1, 3)[:, :2]
    if len(ring) < 3:
        return np.ones(len(pts), dtype=bool)
    a, b = ring[:, None, :], np.roll(ring, -1, axis=0)[:, None, :]
    left = (b[..., 0] - a[..., 0]) * (pts[None, :, 1] - a[..., 1]) - (pts[None, :, 0] - a[..., 0]) * (
        b[..., 1] - a[..., 1]
    )
    up = (a[..., 1] <= pts[None, :, 1]) & (b[..., 1] > pts[None, :, 1]) & (left > 0)
    down = (b[..., 1] <= pts[None, :, 1]) & (a[..., 1] > pts[None, :, 1]) & (left < 0)
    return (up.sum(axis=0) - down.sum(axis=0)) != 0


def open_part(pois: np.ndarray, below_cut: list[int], views: np.ndarray, radius: float) -> list[int]:
    """Indices of ``pois`` left open when a loop completes: those of the loop below's frames cut off by
    the top of the view (``below_cut``) that this loop, from its capture positions ``views``, did not go
    round (seen from above), and the POIs outside it within ``radius`` (horizontally) of those: the same
    part seen uncut from its side, one of which left finished would hide the whole part from exploration.

    A taller part beside the structure is gone round by the base loop and passed by the next, whose camera
    is on the structure (issue 13: a 1.8 m wall piece 1 m from a 1.2 m L, its upper 0.5 m never seen).
    Fewer than three positions enclose nothing: nothing is left open.
    """
    points = np.asarray(pois, dtype=float).reshape(-1, 3)
    ring = np.asarray(views, dtype=float).reshape(-1, 3)
    if not below_cut or len(ring) < 3:
        return []
    outside = ~inside_loop(points, ring)
    left = [i for i in below_cut if outside[i]]
    if not left:
        return []
    gap = np.linalg.norm(points[:, None, :2] - points[None, left, :2], axis=2).min(axis=1)
    return sorted({*left, *np.flatnonzero(outside & (gap < radius)).tolist()})


def loop_complete(state: LevelState, visited: bool, max_loop_steps: int) -> bool:
    """Is the loop in progress complete: a revisit (``visited``, scene recognition), or ``max_loop_steps``
    frames observed (0 = no limit)? Then it climbs, unless it is the last."""
    forced = bool(max_loop_steps) and state.steps >= max_loop_steps
    return visited or forced


def last_loop(
    state: LevelState,
    level: int,
    next_altitude: float,
    max_levels: int,
    top_fraction: float,
    top_run: int = 0,
) -> bool:
    """Is the completed loop at ``level`` the last: ``max_levels`` loops flown (0 = no limit), or
    :func:`level_finished` at ``next_altitude``?"""
    last_level = bool(max_levels) and level + 1 >= max_levels
    return last_level or level_finished(state, next_altitude, top_fraction, top_run)


def along_loop(loop: np.ndarray, position: np.ndarray, step: float) -> int | None:
    """The index of the first ``loop`` position (in loop order, round the end) at least ``step`` along the
    loop (horizontally) after the one nearest ``position``; None with fewer than three positions.

    A higher loop round a cluster loses its surface where a member lower than the level is below the
    view (held-out gen901: the loop at 1.4 m round a 1.5 m T, a 0.7 m block and a 3 m tower, lost at the
    block, abandoned; the tower's upper levels were never flown): it flies on along the base loop, which
    went round them all, until something is in view again.
    """
    ring = np.asarray(loop, dtype=float).reshape(-1, 3)
    if len(ring) < 3:
        return None
    start = int(np.argmin(np.linalg.norm(ring[:, :2] - np.asarray(position, dtype=float)[:2], axis=1)))
    run = 0.0
    for k in range(1, len(ring)):
        i, j = (start + k - 1) % len(ring), (start + k) % len(ring)
        run += float(np.linalg.norm(ring[j, :2] - ring[i, :2]))
        if run >= step:
            return j
    return None
