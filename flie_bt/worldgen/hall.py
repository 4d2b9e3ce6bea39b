"""Family ``hall``: a long low building, 4.8-7.2 m long, 1.2-1.8 m wide, 0.6-1.2 m high.

Lower than (or level with) the take-off altitude: the loop's first level already sees the roof, and the
long faces give scene recognition many similar views.
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import CELL, Shape, centred, rows_for, stack_cells

FAMILY = "hall"
BAY = 1.2  # m: the hall's blocks are 1.2 m long (fewer bodies for the simulator)


def build(rng: np.random.Generator) -> Shape:
    """One hall."""
    nx, ny = int(rng.integers(4, 7)), int(rng.integers(2, 4))
    rows, h = rows_for(rng, 0.6, 1.2)
    cells = [(i, j) for i in range(nx) for j in range(ny)]
    variant = f"{nx * BAY:.1f} x {ny * CELL:.1f} m, {rows * h:.2f} m high"
    return centred(FAMILY, variant, stack_cells(cells, rows, h, cell=(BAY, CELL)))
