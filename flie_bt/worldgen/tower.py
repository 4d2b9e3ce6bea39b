"""Family ``tower``: a slender tower 2.7-3.5 m high on a 1x1 to 2x2 cell plan.

Many loop levels round a small plan: the climb, scene recognition on a short loop, and the geofence's
ceiling (the world's fence is 2 m above the highest block).
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import Shape, centred, rows_for, stack_cells

FAMILY = "tower"


def build(rng: np.random.Generator) -> Shape:
    """One tower."""
    nx, ny = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    rows, h = rows_for(rng, 2.7, 3.5)
    cells = [(i, j) for i in range(nx) for j in range(ny)]
    return centred(FAMILY, f"{nx}x{ny} cells, {rows * h:.2f} m high", stack_cells(cells, rows, h))
