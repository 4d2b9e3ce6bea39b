"""Placing generated shapes round the start, and the geofence that goes with them.

Rules (why each): the first structure's nearest point is 2.2-2.8 m from the take-off column, so it is
>= 2 m clear and inside exploration's 3 m detection range (E2 from the start must be able to find
something); every later structure is placed off an earlier one at a gap drawn, half of the time, below
2·d_safety (0.6-1.9 m: a pass between them is tight) and otherwise 2-4 m, on any bearing, and never
closer than 2 m to the take-off column. Each structure has its own yaw (any).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.backends.pybullet.world import Box, Structure
from flie_bt.worldgen.shapes import Shape

START_CLEARANCE = 2.0  # m, the least distance from the take-off column to any structure
FIRST_RANGE = (2.2, 2.8)  # m, the first structure's distance from the take-off column
CLOSE_GAP = (0.6, 1.9)  # m, gaps below 2·d_safety (d_safety = 1 m)
FAR_GAP = (2.0, 4.0)  # m
MIN_GAP = 0.5  # m, structures never closer than this to each other
FENCE_MARGIN = 4.0  # m, horizontal room round the structures and the start
FENCE_HEADROOM = 2.0  # m above the highest block (the loops climb one level past the top)
FENCE_CEILING = 3.5  # m, the least fence top
#: The take-off column: where the vehicle stands and climbs (m).
TAKEOFF_COLUMN = np.array([[0.0, 0.0, z] for z in np.arange(0.0, 1.61, 0.1)])


@dataclass(frozen=True)
class Placed:
    """A shape turned by ``yaw_deg`` and moved to ``offset`` (x, y), as world boxes."""

    shape: Shape
    yaw_deg: float
    offset: tuple[float, float]

    @property
    def boxes(self) -> tuple[Box, ...]:
        yaw = math.radians(self.yaw_deg)
        c, s = math.cos(yaw), math.sin(yaw)
        out = []
        for b in self.shape.blocks:
            x, y, z = b.center
            center = np.array([c * x - s * y + self.offset[0], s * x + c * y + self.offset[1], z])
            out.append(Box(np.round(center, 7), np.array(b.size, dtype=float), yaw))
        return tuple(out)

    def structure(self, name: str = "s") -> Structure:
        return Structure(name, self.boxes)


def start_distance(structure: Structure) -> float:
    """Least distance (m) from the take-off column to ``structure``."""
    return float(structure.distance(TAKEOFF_COLUMN).min())


def gap(a: Structure, b: Structure) -> float:
    """Least distance (m) between two structures standing on the ground, to within a few cm: from the
    sides of b's blocks (sampled every 0.1 m round each block at its mid-height) to a."""
    return float(a.distance(_side_samples(b)).min())


def _side_samples(structure: Structure, spacing: float = 0.1) -> np.ndarray:
    points = []
    for box in structure.boxes:
        hx, hy = box.size[0] / 2, box.size[1] / 2
        nx, ny = max(2, math.ceil(box.size[0] / spacing) + 1), max(2, math.ceil(box.size[1] / spacing) + 1)
        xs, ys = np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny)
        ring = np.vstack(
            [
                np.c_[xs, np.full(nx, -hy)],
                np.c_[xs, np.full(nx, hy)],
                np.c_[np.full(ny, -hx), ys],
                np.c_[np.full(ny, hx), ys],
            ]
        )
        local = np.c_[ring, np.zeros(len(ring))]
        points.append(box.center + local @ box.rotation.T)
    return np.vstack(points)


def place(shapes: list[Shape], rng: np.random.Generator, attempts: int = 24) -> list[Placed]:
    """Place ``shapes`` in order; a later shape that fits nowhere after ``attempts`` bearings is dropped."""
    placed: list[Placed] = []
    for index, shape in enumerate(shapes):
        yaw = round(float(rng.uniform(-180.0, 180.0)), 1)
        for _ in range(attempts):
            if index == 0:
                bearing, target = float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(*FIRST_RANGE))
                anchor = None
            else:
                anchor = placed[int(rng.integers(len(placed)))]
                bearing = float(rng.uniform(-math.pi, math.pi))
                target = float(rng.uniform(*(CLOSE_GAP if rng.random() < 0.5 else FAR_GAP)))
            candidate = _slide(shape, yaw, bearing, target, anchor)
            if candidate is not None and _fits(candidate, placed, first=index == 0):
                placed.append(candidate)
                break
    return placed


def _slide(shape: Shape, yaw: float, bearing: float, target: float, anchor: Placed | None) -> Placed | None:
    """Move the shape out along ``bearing`` (from the start, or from ``anchor``'s centre) until its
    distance to the start (or to the anchor) is ``target``; None when that does not converge."""
    origin = np.zeros(2) if anchor is None else np.asarray(anchor.offset)
    direction = np.array([math.cos(bearing), math.sin(bearing)])
    radius = target + 2.0
    for _ in range(30):
        candidate = Placed(shape, yaw, tuple(float(v) for v in origin + radius * direction))
        s = candidate.structure()
        d = start_distance(s) if anchor is None else gap(anchor.structure(), s)
        if abs(d - target) < 0.01:
            return candidate
        radius += target - d
    return None


def _fits(candidate: Placed, placed: list[Placed], first: bool) -> bool:
    s = candidate.structure()
    d = start_distance(s)
    if d < START_CLEARANCE or (first and not FIRST_RANGE[0] - 0.02 <= d <= FIRST_RANGE[1] + 0.02):
        return False
    return all(gap(p.structure(), s) >= MIN_GAP for p in placed)


def geofence(structures: list[Structure], start: np.ndarray) -> tuple[list[float], list[float]]:
    """The fence: the structures' and the start's bounds, FENCE_MARGIN round, headroom above."""
    lows = [s.bounds[0] for s in structures] + [start]
    highs = [s.bounds[1] for s in structures] + [start]
    lo, hi = np.min(lows, axis=0), np.max(highs, axis=0)
    top = max(FENCE_CEILING, float(hi[2]) + FENCE_HEADROOM)
    lower = [round(float(lo[0]) - FENCE_MARGIN, 2), round(float(lo[1]) - FENCE_MARGIN, 2), -0.5]
    upper = [round(float(hi[0]) + FENCE_MARGIN, 2), round(float(hi[1]) + FENCE_MARGIN, 2), round(top, 2)]
    return lower, upper
