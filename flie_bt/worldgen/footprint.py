"""Families ``l_shape``, ``u_shape``, ``t_shape``: one-cell-thick walls of blocks on L, U and T plans.

What they test: concave corners (the inspection loop turns inwards), the narrow yard between a U's arms
(0.6-3.0 m: often narrower than 2·d_safety, so the loop cannot enter it) and the T's two inside corners.
Heights 0.9-2.4 m.
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import CELL, Shape, centred, rows_for, stack_cells


def l_shape(rng: np.random.Generator) -> Shape:
    """Two arms at a right angle, 1-2 cells thick."""
    a, b, t = int(rng.integers(3, 7)), int(rng.integers(3, 6)), int(rng.integers(1, 3))
    cells = {(i, j) for i in range(a) for j in range(t)} | {(i, j) for i in range(t) for j in range(b)}
    rows, h = rows_for(rng, 0.9, 2.4)
    return centred("l_shape", f"arms {a}x{b} cells, {t} thick, {rows * h:.2f} m", stack_cells(cells, rows, h))


def u_shape(rng: np.random.Generator) -> Shape:
    """A base and two arms around a yard 1-5 cells wide."""
    w, arm = int(rng.integers(3, 8)), int(rng.integers(2, 5))
    cells = (
        {(i, 0) for i in range(w)} | {(0, j) for j in range(arm + 1)} | {(w - 1, j) for j in range(arm + 1)}
    )
    rows, h = rows_for(rng, 0.9, 2.4)
    yard = (w - 2) * CELL
    return centred(
        "u_shape", f"yard {yard:.1f} m x {arm * CELL:.1f} m, {rows * h:.2f} m", stack_cells(cells, rows, h)
    )


def t_shape(rng: np.random.Generator) -> Shape:
    """A bar and a stem from its middle."""
    a, s = int(rng.integers(3, 8)), int(rng.integers(2, 5))
    mid = a // 2
    cells = {(i, s) for i in range(a)} | {(mid, j) for j in range(s)}
    rows, h = rows_for(rng, 0.9, 2.4)
    return centred("t_shape", f"bar {a} cells, stem {s} cells, {rows * h:.2f} m", stack_cells(cells, rows, h))
