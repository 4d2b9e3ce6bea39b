"""Inspect's ``hold_standoff`` corrections of the loop's next view pose (pure functions; the behaviour
keeps the queued wing view and the stall count between steps).

The held pose is d_safety from what was seen (``planning.standoff``), turned to a concave corner's
next wing. A loop whose held pose stays where the vehicle is, or goes back to where it was a few steps
ago, for ``stall_steps`` steps in a row (a step pushed back by what lies beside it) flies the paper's
uncorrected step once. A pose the safety layer
refused as too near a seen voxel is moved just clear of it, once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flie_bt.angles import wrap_angle
from flie_bt.planning.exclusion import exclude_near
from flie_bt.planning.inspection import ViewPose
from flie_bt.planning.standoff import clear_of, clearance, corner_turn, pass_narrow_gap


@dataclass(frozen=True)
class HoldParams:
    """Inspect's parameters of the same names (``passage_standoff`` None: never squeeze)."""

    d_safety: float
    gap_tolerance: float
    gap_turn_deg: float
    passage_standoff: float | None
    corner_turn_deg: float
    corner_view: bool
    stall_steps: int
    position_tolerance: float
    yaw_tolerance: float
    exclude_radius: float = 0.0


def held_view(
    position: np.ndarray,
    planned: ViewPose,
    seen: np.ndarray,
    obstacles: np.ndarray | None,
    p: HoldParams,
    finished: np.ndarray | None = None,
) -> tuple[ViewPose, ViewPose | None]:
    """The ``planned`` pose at d_safety from what was ``seen`` (finished structures included: they are
    obstacles) and the safety layer's ``obstacles``, turned to a concave corner's next wing; with
    ``corner_view`` the corner's view (half-way round) comes first, and the wing's is returned second,
    to fly after it.

    A wing within ``exclude_radius`` (horizontally) of a ``finished`` structure's POIs is no wing: it is
    that structure, beside the one inspected (a 0.6 m wall piece 1 m from a finished L: turned to the L,
    the next frame held nothing to inspect, and the piece was lost). The pose still keeps d_safety from
    it; the view stays on the face it follows.
    """
    held = pass_narrow_gap(
        position,
        planned.position,
        seen,
        p.d_safety,
        obstacles,
        p.gap_tolerance,
        p.gap_turn_deg,
        p.passage_standoff,
    )
    wing = corner_turn(held, planned.yaw, p.corner_turn_deg)
    if wing is not None and held.decided_by is not None:
        point = np.asarray(held.decided_by, dtype=float).reshape(1, 3)
        if len(exclude_near(point, finished, p.exclude_radius)) == 0:  # a finished structure's point
            wing = None
    if wing is None:
        return ViewPose(position=held.position, yaw=planned.yaw), None
    if not p.corner_view:
        return ViewPose(position=held.position, yaw=wing), None
    halfway = planned.yaw + 0.5 * float(wrap_angle(wing - planned.yaw))
    return ViewPose(position=held.position, yaw=float(wrap_angle(halfway))), ViewPose(
        position=held.position, yaw=wing
    )


def unless_stalled(
    stalled: int,
    here: ViewPose,
    planned: ViewPose,
    held: ViewPose,
    p: HoldParams,
    recent: Sequence[ViewPose] = (),
) -> tuple[ViewPose, int, bool]:
    """(pose, stall count, fired): ``held``, unless it has been where the vehicle is (``here``) or one
    of the ``recent`` capture poses of this loop for ``stall_steps`` steps in a row counting this one:
    then the paper's ``planned`` step, once (it moves O_h along the face; the safety layer checks its
    path), and the count starts afresh.

    Why the recent poses: pushed back and forth between two surfaces, a loop can go round a few poses
    a few centimetres apart, never the same as the last (benchmark gen903: six poses, 0.4 m across,
    for 650 s, until the time limit)."""

    def at(pose: ViewPose) -> bool:
        moved = float(np.linalg.norm(held.position - pose.position))
        return moved < p.position_tolerance and abs(float(wrap_angle(held.yaw - pose.yaw))) < p.yaw_tolerance

    still = at(here) or any(at(pose) for pose in recent)
    stalled = stalled + 1 if still else 0
    if not p.stall_steps or stalled < p.stall_steps:
        return held, stalled, False
    return planned, 0, True


def cleared(
    planned: ViewPose,
    obstacle: np.ndarray,
    refused_clearance: float,
    margin: float,
    seen: np.ndarray,
    obstacles: np.ndarray | None,
) -> ViewPose | None:
    """``planned`` moved ``margin`` beyond the clearance (``refused_clearance``) from the seen
    ``obstacle`` it was refused for (a near miss by a corner's voxels), if that keeps as clear of
    everything else seen; else None (it moved into something else)."""
    distance = float(refused_clearance) + margin
    moved = clear_of(planned.position, obstacle, distance)
    if clearance(moved, seen, obstacles) < distance - 0.5 * margin:
        return None
    return ViewPose(position=moved, yaw=planned.yaw)
