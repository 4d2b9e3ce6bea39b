"""Family ``wall``: a thin wall (0.15-0.3 m) of bricks with one or two breaches.

A breach is a run of missing columns 0.6-2.4 m wide (the full height), or, one time in four, a window
(missing blocks above the bottom row). A breach wider than 2·d_safety cannot be seen across from the
standoff: the inspection has to stop at its edges (the multi-structure mission's case), a narrower one
tempts the planner to fly through a gap the vehicle may not fit.
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import Shape, centred, rows_for, stack_cells

FAMILY = "wall"
BRICK = 0.6  # m, along the wall


def build(rng: np.random.Generator) -> Shape:
    """One wall."""
    cols = int(rng.integers(6, 11))
    thickness = float(rng.choice([0.15, 0.2, 0.3]))
    rows, h = rows_for(rng, 1.2, 2.4)
    missing: set[tuple[int, int, int]] = set()
    notes = []
    taken: set[int] = set()
    for _ in range(1 if rng.random() < 0.7 else 2):
        width = int(rng.integers(1, 5))
        start = int(rng.integers(1, max(2, cols - width)))
        span = set(range(start, min(start + width, cols - 1)))
        if not span or span & taken or any(c - 1 in taken or c + 1 in taken for c in span):
            continue
        taken |= span
        if rng.random() < 0.25 and rows >= 3:  # a window: the bottom row stays
            r0 = int(rng.integers(1, rows - 1))
            rows_gone = range(r0, int(rng.integers(r0 + 1, rows + 1)))
            notes.append(f"window {len(span) * BRICK:.1f} m")
        else:
            rows_gone = range(rows)
            notes.append(f"breach {len(span) * BRICK:.1f} m")
        missing |= {(c, 0, r) for c in span for r in rows_gone}
    cells = [(c, 0) for c in range(cols)]
    blocks = stack_cells(cells, rows, h, cell=(BRICK, thickness), missing=missing)
    variant = f"{cols * BRICK:.1f} m x {thickness:.2f} m, {rows * h:.2f} m high, " + (
        ", ".join(notes) or "whole"
    )
    return centred(FAMILY, variant, blocks)
