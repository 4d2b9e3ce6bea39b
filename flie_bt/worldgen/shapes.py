"""The generator's building material: blocks in a structure's own frame, and grids of them.

A family module returns a :class:`Shape`: axis-aligned blocks in the structure's local frame (metres,
z up from the ground), footprint centred on the origin. :mod:`flie_bt.worldgen.layout` turns and places
it. Blocks of one shape touch but never overlap, so the world loader's volume stays exact.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

#: EverBlock-like cell: 0.6 m square in plan.
CELL = 0.6
#: Block heights a structure may be stacked from (m).
BLOCK_HEIGHTS = (0.25, 0.3, 0.35)


@dataclass(frozen=True)
class Block:
    """One block in the shape's frame: centre and full size (m)."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """What a family builds: its blocks and a one-line description of the variant drawn."""

    family: str
    variant: str
    blocks: tuple[Block, ...]

    @property
    def height(self) -> float:
        """Top of the highest block (m)."""
        return max(b.center[2] + b.size[2] / 2 for b in self.blocks)


def rows_for(rng: np.random.Generator, low: float, high: float) -> tuple[int, float]:
    """(rows, block height) whose product lies in [low, high] m, drawn uniformly among the choices."""
    options = [(n, h) for h in BLOCK_HEIGHTS for n in range(1, 40) if low - 1e-9 <= n * h <= high + 1e-9]
    return options[int(rng.integers(len(options)))]


def stack_cells(
    cells: Iterable[tuple[int, int]],
    rows: int,
    block_height: float,
    cell: tuple[float, float] = (CELL, CELL),
    missing: Iterable[tuple[int, int, int]] = (),
) -> list[Block]:
    """Columns of ``rows`` blocks on grid ``cells`` (ix, iy), minus the ``missing`` (ix, iy, row)."""
    gone = set(missing)
    blocks = []
    for ix, iy in sorted(set(cells)):
        for row in range(rows):
            if (ix, iy, row) in gone:
                continue
            center = ((ix + 0.5) * cell[0], (iy + 0.5) * cell[1], (row + 0.5) * block_height)
            blocks.append(Block(center, (cell[0], cell[1], block_height)))
    return blocks


def centred(family: str, variant: str, blocks: Iterable[Block]) -> Shape:
    """The blocks moved so that their footprint's bounding box is centred on the origin."""
    blocks = list(blocks)
    lo = np.min([np.subtract(b.center, np.divide(b.size, 2)) for b in blocks], axis=0)
    hi = np.max([np.add(b.center, np.divide(b.size, 2)) for b in blocks], axis=0)
    shift = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    moved = tuple(Block(tuple(float(v) for v in np.subtract(b.center, shift)), b.size) for b in blocks)
    return Shape(family, variant, moved)
