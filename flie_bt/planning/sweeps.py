"""The views an exploration policy flies through (pure functions; the Explore behaviour flies them).

E1 and E2 turn on the spot through their headings. E3 backtracks the base loop (``e3_poses``): reached
along the flown path first (route waypoints, flown through without scoring: the *transits*), each
outward view optionally preceded by a view facing the structure that corrects the standoff against
pose drift instead of scoring (the *anchors*); the correction carries over to the later views. The
poses an earlier E3 left over (another structure's loop) come after the base loop's, reached along the
flown path in turn and ``spaced`` out: E3 there only looks for what was missed. First of all come the
views back at the parts the inspection left open (``open_part_views``): inside the base loop, no outward
view sees them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from flie_bt.planning.exploration import e3_poses
from flie_bt.planning.inspection import ViewPose, positions
from flie_bt.planning.trail import route_along, route_poses


@dataclass(frozen=True)
class Sweep:
    """The views in flight order, the indices of those only flown through (``transits``) or that
    re-anchor instead of scoring (``anchors``), and the view to try instead of one the safety layer
    refuses (``fallbacks``, by index: E3's outward view at the stored pose itself, without its margin)."""

    views: tuple[ViewPose, ...] = ()
    transits: frozenset[int] = frozenset()
    anchors: frozenset[int] = frozenset()
    fallbacks: Mapping[int, ViewPose] = field(default_factory=dict)


def turn_on_spot(position: np.ndarray, headings: Sequence[float] | np.ndarray) -> Sweep:
    """Views at ``position`` with each of ``headings`` (E1, E2)."""
    p = np.asarray(position, dtype=float)
    return Sweep(tuple(ViewPose(p, float(y)) for y in headings))


def backtrack_views(stored: Sequence[ViewPose], margin: float, reanchor: bool) -> list[ViewPose]:
    """E3's views of the base loop ``stored``: the outward poses ``margin`` farther out, each preceded by
    the stored pose itself (facing the structure) with ``reanchor``."""
    outward = e3_poses(stored, margin)
    if not reanchor:
        return outward
    views: list[ViewPose] = []
    for facing, away in zip(reversed(stored), outward, strict=True):
        views += [ViewPose(facing.position, facing.yaw), away]
    return views


def backtrack_route(
    paths: Sequence[np.ndarray],
    position: np.ndarray,
    yaw: float,
    first: ViewPose,
    link_radius: float,
    tolerance: float,
) -> list[ViewPose]:
    """Waypoints along the flown ``paths`` from the vehicle to the ``first`` view (that view excluded)."""
    waypoints = route_along(paths, position, first.position, link_radius, tolerance)
    return route_poses(waypoints, yaw, first.yaw)[:-1]


def backtrack_sweep(
    transit: Sequence[ViewPose],
    views: Sequence[ViewPose],
    reanchor: bool,
    fallbacks: Sequence[ViewPose | None] = (),
) -> Sweep:
    """``transit`` then ``views``; with ``reanchor`` every other view (the facing ones) re-anchors;
    ``fallbacks`` (per view, None for none) are tried instead of a view the safety layer refuses."""
    anchors = range(0, len(views), 2) if reanchor else ()
    return Sweep(
        tuple(transit) + tuple(views),
        transits=frozenset(range(len(transit))),
        anchors=frozenset(len(transit) + i for i in anchors),
        fallbacks={len(transit) + i: pose for i, pose in enumerate(fallbacks) if pose is not None},
    )


def joined(sweeps: Sequence[Sweep]) -> Sweep:
    """``sweeps`` flown one after the other, their transits and anchors renumbered."""
    views: list[ViewPose] = []
    transits: set[int] = set()
    anchors: set[int] = set()
    fallbacks: dict[int, ViewPose] = {}
    for sweep in sweeps:
        transits |= {len(views) + i for i in sweep.transits}
        anchors |= {len(views) + i for i in sweep.anchors}
        fallbacks |= {len(views) + i: pose for i, pose in sweep.fallbacks.items()}
        views += sweep.views
    return Sweep(tuple(views), frozenset(transits), frozenset(anchors), fallbacks)


def spaced(poses: Sequence[ViewPose], spacing: float) -> list[int]:
    """Indices (ascending) of the loop ``poses`` kept to backtrack them from the last one at least
    ``spacing`` apart along the loop; every index with ``spacing`` 0."""
    if not poses:
        return []
    kept, run = [len(poses) - 1], 0.0
    for i in range(len(poses) - 2, -1, -1):
        run += float(np.linalg.norm(np.asarray(poses[i + 1].position) - np.asarray(poses[i].position)))
        if run >= spacing:
            kept.append(i)
            run = 0.0
    return kept[::-1]


def anchor_correction(
    position: np.ndarray, poi: np.ndarray, d_safety: float
) -> tuple[float, np.ndarray] | None:
    """(standoff, horizontal correction) that brings ``position`` to ``d_safety`` from ``poi`` along the
    line between them; None when the point is straight above or below."""
    offset = np.asarray(poi, dtype=float)[:2] - position[:2]
    distance = float(np.linalg.norm(offset))
    if distance < 1e-6:
        return None
    return distance, offset / distance * (distance - d_safety)


def open_part_views(loop: Sequence[ViewPose], pois: np.ndarray, spacing: float) -> list[ViewPose]:
    """Views back at the parts a finished inspection left open (``pois``: seen cut off by the top of
    the view, and no higher loop went round them), from its base ``loop``: the loop poses nearest to
    them, at least ``spacing`` apart along the loop (``spaced``), in loop order, each facing its
    nearest open POI.

    Such a part is often inside the base loop: a taller member of a cluster the base loop went round
    whole, passed by the next loop (held-out gen916: a 2.0 m T beside a 1.2 m wall, its upper part never
    seen). Looking outward, E3 never faces it, and the mission ended with the part unseen.
    """
    points = np.asarray(pois, dtype=float).reshape(-1, 3)
    if not len(loop) or not len(points):
        return []
    ring = positions(loop)
    gap = np.linalg.norm(ring[:, None, :2] - points[None, :, :2], axis=2)
    nearest = sorted({int(i) for i in np.argmin(gap, axis=0)})
    views = []
    for k in spaced([loop[i] for i in nearest], spacing):
        i = nearest[k]
        offset = points[int(np.argmin(gap[i]))][:2] - ring[i, :2]
        views.append(ViewPose(ring[i].copy(), float(np.arctan2(offset[1], offset[0]))))
    return views
