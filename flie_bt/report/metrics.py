"""Metrics of a run against the world's ground truth: standoff, clearance, path, time, coverage.

Pure functions of arrays (numpy/scipy), so that the same numbers come out of a live run and of a
rebuild from the run directory's files.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from flie_bt.boxes import nearest_box_distance
from flie_bt.report.truth import StructureTruth


def standoff_errors(
    distance: np.ndarray, desired: float, mask: np.ndarray | None = None
) -> tuple[float, float]:
    """(mean, max) of |distance − desired| over the finite distances selected by ``mask``.

    NaN, NaN when nothing is selected (no inspection happened): "no data" must not read as "perfect".
    """
    d = np.asarray(distance, dtype=float)
    sel = np.isfinite(d) if mask is None else (np.isfinite(d) & np.asarray(mask, dtype=bool))
    if not sel.any():
        return float("nan"), float("nan")
    err = np.abs(d[sel] - desired)
    return float(err.mean()), float(err.max())


def behaviour_mask(behaviours: Sequence[str], names: Sequence[str]) -> np.ndarray:
    """Rows whose active behaviour contains any of ``names`` (case-insensitive), e.g. ("Inspect",)."""
    keys = [n.lower() for n in names]
    return np.array([any(k in b.lower() for k in keys) for b in behaviours], dtype=bool)


def path_length(positions: np.ndarray) -> float:
    """Length (m) of the polyline through ``positions`` (N,3); segments touching a NaN are skipped."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return float(seg[np.isfinite(seg)].sum())


def mission_time(t: np.ndarray) -> float:
    """Time span (s) covered by the stamps (0 for fewer than two)."""
    t = np.asarray(t, dtype=float)
    t = t[np.isfinite(t)]
    return float(t.max() - t.min()) if len(t) >= 2 else 0.0


def min_clearance(
    positions: np.ndarray,
    structures: Sequence[StructureTruth] = (),
    surface_points: np.ndarray | None = None,
    boxes: np.ndarray | None = None,
) -> float:
    """Smallest distance (m) from the flown path to any structure.

    Exact from boxes when the structures have them (negative when the path enters a block); otherwise
    the distance to the nearest ground-truth surface sample (an over-estimate by at most half the
    sample spacing). NaN when there is no path or no structure.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if boxes is None and structures and all(len(s.boxes) for s in structures):
        boxes = np.vstack([s.boxes for s in structures])
    if surface_points is None and structures:
        surface_points = np.vstack([s.surface_points for s in structures])
    if len(p) == 0:
        return float("nan")
    if boxes is not None and len(boxes):
        return float(nearest_box_distance(p, boxes).min())
    if surface_points is not None and len(surface_points):
        d, _ = cKDTree(np.asarray(surface_points, dtype=float)).query(p)
        return float(d.min())
    return float("nan")


def ray_distance(origins: np.ndarray, directions: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance (N,) along each ray from ``origins`` in unit ``directions`` to the first box (K,7) it
    meets (inf: none; 0 from inside a box). Exact slab tests."""
    o_world = np.asarray(origins, dtype=float).reshape(-1, 3)
    d_world = np.asarray(directions, dtype=float).reshape(-1, 3)
    out = np.full(len(o_world), np.inf)
    for cx, cy, cz, sx, sy, sz, yaw in np.asarray(boxes, dtype=float).reshape(-1, 7):
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        o = (o_world - [cx, cy, cz]) @ rot
        d = d_world @ rot
        half = np.array([sx, sy, sz]) / 2.0
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - o) / d, (half - o) / d
        parallel = np.abs(d) < 1e-12  # inside the slab for every t, or never
        inside = np.abs(o) <= half
        lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        t_in, t_out = lo.max(axis=1), hi.min(axis=1)
        met = (t_in <= t_out) & (t_out >= 0.0)
        out = np.where(met, np.minimum(out, np.maximum(t_in, 0.0)), out)
    return out


def faces_a_gap(points: np.ndarray, normals: np.ndarray, boxes: np.ndarray, gap: float) -> np.ndarray:
    """Samples (N,) in front of which no pose holds a standoff of ``gap``/2: their outward normal meets
    a box within ``gap`` (the face across a yard narrower than 2·d_safety), or, ``gap``/2 out from
    them, the free width across (boxes on both sides, horizontally) is less than ``gap`` (the far end
    of such a yard). A concave corner's faces have the other wing on one side only and count. The rays
    start a centimetre out, so a sample's own face never counts."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    ahead = ray_distance(p + 0.01 * n, n, boxes) <= gap
    side = np.stack([-n[:, 1], n[:, 0], np.zeros(len(n))], axis=1)
    length = np.linalg.norm(side, axis=1, keepdims=True)
    side = np.divide(side, length, out=np.zeros_like(side), where=length > 1e-9)
    standoff = p + 0.5 * gap * n
    across = ray_distance(standoff, side, boxes) + ray_distance(standoff, -side, boxes)
    return ahead | ((across < gap) & (length[:, 0] > 1e-9))


@dataclass(frozen=True)
class Coverage:
    """Fraction of each structure's (selected) ground-truth surface within tolerance of the cloud."""

    per_structure: dict[str, float]
    mean: float  # over structures (NaN when there is none)
    gap_fraction: float = 0.0  # area fraction of the selected sides left out as facing a narrow gap


def coverage(
    cloud: np.ndarray,
    structures: Sequence[StructureTruth],
    tolerance: float = 0.1,
    sides_only: bool = True,
    min_z: float | None = None,
    min_gap: float | None = None,
) -> Coverage:
    """Area-weighted fraction of each structure's surface samples that have a cloud point within
    ``tolerance`` (m), and the mean over structures.

    ``sides_only`` keeps the near-vertical surfaces (what a level camera can see: a drone flying level
    loops never sees a top); ``min_z`` drops samples below it (the filter's ground mask: nothing under
    0.2 m is ever in the cloud); ``min_gap`` drops the samples that face another box nearer than it
    (:func:`faces_a_gap`; their share is ``gap_fraction``). A structure with no selected sample is left
    out of the mean.
    """
    c = np.asarray(cloud, dtype=float).reshape(-1, 3)
    c = c[np.all(np.isfinite(c), axis=1)]
    tree = cKDTree(c) if len(c) else None
    out: dict[str, float] = {}
    all_boxes = [s.boxes for s in structures if len(s.boxes)]
    boxes = np.vstack(all_boxes) if all_boxes else np.zeros((0, 7))
    total = dropped = 0.0
    for s in structures:
        sel = s.side_mask() if sides_only else np.ones(len(s.surface_points), dtype=bool)
        if min_z is not None:
            sel &= s.surface_points[:, 2] >= min_z
        if min_gap is not None and len(boxes):
            gap = np.zeros_like(sel)
            gap[sel] = faces_a_gap(s.surface_points[sel], s.surface_normals[sel], boxes, min_gap)
            total += float(s.weights()[sel].sum())
            dropped += float(s.weights()[gap].sum())
            sel &= ~gap
        w = s.weights()[sel]
        if not sel.any() or w.sum() <= 0:
            continue
        if tree is None:
            out[s.name] = 0.0
            continue
        d, _ = tree.query(s.surface_points[sel], distance_upper_bound=tolerance)
        out[s.name] = float(w[np.isfinite(d)].sum() / w.sum())
    mean = float(np.mean(list(out.values()))) if out else float("nan")
    return Coverage(out, mean, dropped / total if total > 0 else 0.0)


def rising_edges(flags: np.ndarray) -> int:
    """Number of 0 → non-zero transitions (a collision that lasts ten steps counts once)."""
    f = np.asarray(flags) > 0
    if len(f) == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))
