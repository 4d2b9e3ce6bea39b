"""Ground truth of a world's structures, as the metrics need it, and surface samplers to make it.

Why a small record of our own: the report must be rebuildable from the run directory alone, so the run
stores the truth it was judged against (``truth.npz``) instead of re-reading a world file that may have
changed. A backend's world loader converts its structures to :class:`StructureTruth` (surface samples
with outward normals, volume, and the boxes when the structure is made of boxes).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: A surface sample counts as a *side* surface when its normal is within 45° of horizontal.
SIDE_NORMAL_MAX_Z = float(np.sin(np.pi / 4))


@dataclass
class StructureTruth:
    """One structure: surface samples (N,3) with outward unit normals (N,3), volume (m³), boxes.

    ``boxes`` is (K,7): centre x, y, z, size x, y, z, yaw (rad) — one row per box the structure is made
    of (empty when it is not made of boxes). Boxes give exact clearances; samples give coverage.
    """

    name: str
    surface_points: np.ndarray
    surface_normals: np.ndarray
    volume: float
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    surface_areas: np.ndarray | None = None  # (N,) m² each sample stands for; None: equal weights

    def weights(self) -> np.ndarray:
        """Area weight of each sample (ones when the areas are unknown)."""
        if self.surface_areas is None:
            return np.ones(len(self.surface_points))
        return np.asarray(self.surface_areas, dtype=float)

    def side_mask(self) -> np.ndarray:
        """Samples on side (near-vertical) surfaces: what a level camera can see."""
        return np.abs(self.surface_normals[:, 2]) < SIDE_NORMAL_MAX_Z


def truth_from_world(world: object, spacing: float = 0.05) -> list[StructureTruth]:
    """Convert a world (``flie_bt.backends.pybullet.world.World`` or anything shaped like it) to truth.

    Duck-typed on purpose: ``report`` does not import a backend. Needs ``world.structures``, each with
    ``name``, ``volume``, ``boxes`` (``center``, ``size``, ``yaw``) and ``surface_samples(spacing)``
    returning ``points``, ``normals`` and ``area``.
    """
    out = []
    for s in world.structures:  # type: ignore[attr-defined]
        samples = s.surface_samples(spacing)
        boxes = np.array([[*b.center, *b.size, b.yaw] for b in s.boxes], dtype=float).reshape(-1, 7)
        out.append(
            StructureTruth(
                name=str(s.name),
                surface_points=np.asarray(samples.points, dtype=float),
                surface_normals=np.asarray(samples.normals, dtype=float),
                volume=float(s.volume),
                boxes=boxes,
                surface_areas=np.asarray(samples.area, dtype=float),
            )
        )
    return out


def _grid(length: float, spacing: float) -> np.ndarray:
    n = max(1, int(np.ceil(length / spacing - 1e-9)))
    return (np.arange(n) + 0.5) * (length / n)


def box_surface(
    center: Sequence[float],
    size: Sequence[float],
    yaw: float = 0.0,
    spacing: float = 0.05,
    faces: Sequence[str] = ("+x", "-x", "+y", "-y", "+z", "-z"),
) -> tuple[np.ndarray, np.ndarray]:
    """Samples on a grid of ``spacing`` over the chosen faces of a yawed box: (points, normals)."""
    c = np.asarray(center, dtype=float)
    s = np.asarray(size, dtype=float)
    pts, nrm = [], []
    for face in faces:
        axis = "xyz".index(face[1])
        sign = 1.0 if face[0] == "+" else -1.0
        u, w = [(axis + 1) % 3, (axis + 2) % 3]
        gu, gw = np.meshgrid(_grid(s[u], spacing) - s[u] / 2, _grid(s[w], spacing) - s[w] / 2, indexing="ij")
        p = np.zeros((gu.size, 3))
        p[:, u], p[:, w], p[:, axis] = gu.ravel(), gw.ravel(), sign * s[axis] / 2
        n = np.zeros_like(p)
        n[:, axis] = sign
        pts.append(p)
        nrm.append(n)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rot = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    p = np.vstack(pts) @ rot.T + c
    n = np.vstack(nrm) @ rot.T
    return p, n


def prism_surface(
    polygon: Sequence[Sequence[float]],
    z0: float,
    z1: float,
    spacing: float = 0.05,
    top: bool = True,
    bottom: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples on a vertical prism over a simple counter-clockwise polygon (e.g. an L footprint)."""
    poly = np.asarray(polygon, dtype=float)
    pts, nrm = [], []
    zs = z0 + _grid(z1 - z0, spacing)
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        edge = b - a
        length = float(np.linalg.norm(edge))
        ts = _grid(length, spacing) / length
        xy = a + ts[:, None] * edge
        gx, gz = np.meshgrid(np.arange(len(xy)), zs, indexing="ij")
        p = np.column_stack([xy[gx.ravel()], gz.ravel()])
        outward = np.array([edge[1], -edge[0], 0.0]) / length
        pts.append(p)
        nrm.append(np.tile(outward, (len(p), 1)))
    if top or bottom:
        from matplotlib.path import Path as MplPath

        lo, hi = poly.min(axis=0), poly.max(axis=0)
        gx, gy = np.meshgrid(
            lo[0] + _grid(hi[0] - lo[0], spacing), lo[1] + _grid(hi[1] - lo[1], spacing), indexing="ij"
        )
        xy = np.column_stack([gx.ravel(), gy.ravel()])
        xy = xy[MplPath(poly).contains_points(xy)]
        for on, z, nz in ((top, z1, 1.0), (bottom, z0, -1.0)):
            if on:
                pts.append(np.column_stack([xy, np.full(len(xy), z)]))
                nrm.append(np.tile([0.0, 0.0, nz], (len(xy), 1)))
    return np.vstack(pts), np.vstack(nrm)


def polygon_area(polygon: Sequence[Sequence[float]]) -> float:
    """Signed area (shoelace), positive for counter-clockwise."""
    p = np.asarray(polygon, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def box_truth(
    name: str, center: Sequence[float], size: Sequence[float], yaw: float = 0.0, spacing: float = 0.05
) -> StructureTruth:
    """A one-box structure standing wherever ``center`` puts it (all six faces sampled)."""
    p, n = box_surface(center, size, yaw, spacing)
    box = np.array([[*center, *size, yaw]], dtype=float)
    return StructureTruth(name, p, n, float(np.prod(size)), box)


def save_truth(path: str | os.PathLike[str], structures: Sequence[StructureTruth]) -> Path:
    """Store the truth in one ``.npz`` (deterministic order) so a run directory is self-contained."""
    path = Path(path)

    def stack(arrays: list[np.ndarray], width: int) -> np.ndarray:
        return np.vstack([np.reshape(a, (-1, width)) for a in arrays]) if arrays else np.zeros((0, width))

    counts = [len(s.surface_points) for s in structures]
    bcounts = [len(s.boxes) for s in structures]
    with open(path, "wb") as out:
        np.savez(
            out,
            names=np.array([s.name for s in structures], dtype=str),
            volumes=np.array([s.volume for s in structures], dtype=float),
            counts=np.array(counts, dtype=np.int64),
            box_counts=np.array(bcounts, dtype=np.int64),
            points=stack([s.surface_points for s in structures], 3),
            normals=stack([s.surface_normals for s in structures], 3),
            boxes=stack([s.boxes for s in structures], 7),
            areas=np.concatenate([s.weights() for s in structures]) if structures else np.zeros(0),
            has_areas=np.array([s.surface_areas is not None for s in structures], dtype=bool),
        )
    return path


def load_truth(path: str | os.PathLike[str]) -> list[StructureTruth]:
    """Read what :func:`save_truth` wrote."""
    with np.load(path, allow_pickle=False) as z:
        names, volumes = z["names"], z["volumes"]
        counts, bcounts = z["counts"], z["box_counts"]
        points, normals, boxes = z["points"], z["normals"], z["boxes"]
        areas, has_areas = z["areas"], z["has_areas"]
    out, i, j = [], 0, 0
    for k in range(len(names)):
        out.append(
            StructureTruth(
                str(names[k]),
                points[i : i + counts[k]],
                normals[i : i + counts[k]],
                float(volumes[k]),
                boxes[j : j + bcounts[k]],
                areas[i : i + counts[k]] if has_areas[k] else None,
            )
        )
        i += int(counts[k])
        j += int(bcounts[k])
    return out
