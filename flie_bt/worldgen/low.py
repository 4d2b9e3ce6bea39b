"""Family ``low``: a squat body 0.6-0.9 m high, below the 1 m take-off altitude.

The camera first sees it from above its top: the nearest point is its roof edge, the loop's first level
is its last, and exploration must tell a low structure from the ground mask.
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import Shape, centred, rows_for, stack_cells

FAMILY = "low"


def build(rng: np.random.Generator) -> Shape:
    """One low body."""
    nx, ny = int(rng.integers(2, 5)), int(rng.integers(2, 4))
    rows, h = rows_for(rng, 0.6, 0.9)
    cells = [(i, j) for i in range(nx) for j in range(ny)]
    return centred(FAMILY, f"{nx}x{ny} cells, {rows * h:.2f} m high", stack_cells(cells, rows, h))
