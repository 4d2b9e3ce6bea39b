"""Family ``block``: a body of blocks with missing ones, protrusions and a free-standing pillar.

The paper's mock-up generalised: a 2-3 x 2-3 cell body 1.2-2.4 m high, 1-3 blocks missing from its
outer surface (notches an inspection must not fly into), 0-2 bricks sticking out of its faces, and, most
of the time, a thin pillar standing 0.3-0.6 m off a face (a discontinuity narrower than the standoff).
"""

from __future__ import annotations

import numpy as np

from flie_bt.worldgen.shapes import CELL, Block, Shape, centred, rows_for, stack_cells

FAMILY = "block"
_FACES = ((1, 0), (-1, 0), (0, 1), (0, -1))  # outward normals in plan


def build(rng: np.random.Generator) -> Shape:
    """One block body."""
    nx, ny = int(rng.integers(2, 4)), int(rng.integers(2, 4))
    rows, h = rows_for(rng, 1.2, 2.4)
    cells = [(ix, iy) for ix in range(nx) for iy in range(ny)]
    surface = [(ix, iy, r) for ix, iy in cells if ix in (0, nx - 1) or iy in (0, ny - 1) for r in range(rows)]
    picks = rng.choice(len(surface), size=int(rng.integers(1, 4)), replace=False)
    missing = [surface[int(i)] for i in picks]
    blocks = stack_cells(cells, rows, h, missing=missing)
    size = np.array([nx * CELL, ny * CELL])
    faces = list(rng.permutation(len(_FACES)))
    n_protrusions = int(rng.integers(0, 3))
    used = set()
    for face_index in faces[:n_protrusions]:
        normal = np.array(_FACES[face_index], dtype=float)
        along = int(rng.integers(0, (ny if normal[0] else nx)))
        row = int(rng.integers(0, rows))
        used.add(face_index)
        blocks.append(_on_face(normal, along, size, 0.0, (0.3, CELL, h), row * h))
    pillar = ""
    free = [f for f in faces if f not in used]
    if free and rng.random() < 0.75:
        normal = np.array(_FACES[free[0]], dtype=float)
        gap = float(rng.uniform(0.3, 0.6))
        p_rows = int(rng.integers(max(1, rows // 2), rows + 1))
        along = int(rng.integers(0, (ny if normal[0] else nx)))
        for r in range(p_rows):
            blocks.append(_on_face(normal, along, size, gap, (0.3, 0.3, h), r * h))
        pillar = f", pillar {gap:.2f} m off"
    variant = f"{nx}x{ny} cells, {rows * h:.2f} m, {len(missing)} missing, {n_protrusions} protruding{pillar}"
    return centred(FAMILY, variant, blocks)


def _on_face(
    normal: np.ndarray,
    along: int,
    body: np.ndarray,
    gap: float,
    size: tuple[float, float, float],
    z0: float,
) -> Block:
    """A block outside the body's face ``normal`` (depth ``size[0]`` outward, width ``size[1]``),
    ``gap`` m off it, centred on cell ``along`` of the face, its base at ``z0``."""
    depth, width, height = size
    if normal[0]:
        x = body[0] / 2 + normal[0] * (body[0] / 2 + gap + depth / 2)
        y = (along + 0.5) * CELL
        dims = (depth, width, height)
    else:
        x = (along + 0.5) * CELL
        y = body[1] / 2 + normal[1] * (body[1] / 2 + gap + depth / 2)
        dims = (width, depth, height)
    return Block((float(x), float(y), z0 + height / 2), dims)
