"""PyBullet bodies for a world: a textured ground plane and one static, textured box per block.

Textures are generated here, procedurally and seeded (no downloaded assets): each block gets its own
pattern of shapes and strokes on its base colour, so ORB finds corners on every face and different faces
look different (scene recognition must tell the start of a loop from the rest of it). The images are
written as PNG to a directory the caller owns and loaded with ``p.loadTexture``.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

from flie_bt.backends.pybullet.world import Box, World

#: Base colours of plastic blocks (RGB 0..1), picked per block when the world gives none.
PALETTE = (
    (0.80, 0.15, 0.12),
    (0.95, 0.75, 0.10),
    (0.15, 0.35, 0.75),
    (0.20, 0.60, 0.25),
    (0.90, 0.90, 0.88),
    (0.25, 0.25, 0.28),
    (0.90, 0.45, 0.10),
)


def block_texture(seed: int, color: tuple[float, float, float] | None = None, size: int = 256) -> np.ndarray:
    """A seeded RGB texture (size x size x 3, uint8) with many high-contrast corners for ORB."""
    rng = np.random.default_rng(seed)
    base = np.array(color if color is not None else PALETTE[int(rng.integers(len(PALETTE)))])
    img = np.empty((size, size, 3), dtype=np.uint8)
    img[:] = (base * 255).astype(np.uint8)
    # Fine grain so flat areas are not perfectly flat (the renderer samples texels nearest-neighbour).
    grain = rng.normal(0.0, 10.0, (size, size, 1))
    img = np.clip(img.astype(float) + grain, 0, 255).astype(np.uint8)
    h, _, _ = colorsys.rgb_to_hsv(*base)
    n_shapes = 28
    for _ in range(n_shapes):
        hue = (h + rng.uniform(-0.5, 0.5)) % 1.0
        rgb = colorsys.hsv_to_rgb(hue, rng.uniform(0.3, 1.0), rng.uniform(0.1, 1.0))
        col = tuple(int(255 * c) for c in rgb)
        kind = rng.integers(4)
        x, y = (int(v) for v in rng.integers(0, size, 2))
        r = int(rng.integers(size // 24, size // 6))
        if kind == 0:
            cv2.rectangle(img, (x - r, y - r // 2), (x + r, y + r // 2), col, -1)
        elif kind == 1:
            pts = rng.integers(-r, r, (int(rng.integers(3, 6)), 2)) + np.array([x, y])
            cv2.fillPoly(img, [pts.astype(np.int32)], col)
        elif kind == 2:
            cv2.circle(img, (x, y), r // 2, col, -1)
            cv2.circle(img, (x, y), max(1, r // 5), tuple(255 - c for c in col), -1)
        else:
            x2, y2 = (int(v) for v in rng.integers(0, size, 2))
            cv2.line(img, (x, y), (x2, y2), col, int(rng.integers(2, 6)))
    # A dark border: block edges read as edges, like the seams between real blocks.
    cv2.rectangle(img, (0, 0), (size - 1, size - 1), (20, 20, 20), max(2, size // 64))
    return img


def ground_texture(seed: int, size: int = 512, tiles: int = 16) -> np.ndarray:
    """A seeded grey tile floor with speckle (gives ORB something below the horizon too)."""
    rng = np.random.default_rng(seed)
    cell = size // tiles
    levels = rng.uniform(90, 150, (tiles, tiles))
    img = np.kron(levels, np.ones((cell, cell)))[..., None].repeat(3, axis=2)
    img = img + rng.normal(0.0, 12.0, img.shape)
    img[::cell, :] = 60
    img[:, ::cell] = 60
    return np.clip(img, 0, 255).astype(np.uint8)


def write_texture(image: np.ndarray, path: Path) -> Path:
    """Write an RGB image as PNG (OpenCV writes BGR)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write texture {path}")
    return path


def _quaternion_yaw(yaw: float) -> list[float]:
    return list(p.getQuaternionFromEuler([0.0, 0.0, yaw]))


@dataclass
class SceneBodies:
    """Body ids of a built scene: which body is the ground and which structure owns each block."""

    ground: int
    structure_of: dict[int, str]  # block body id -> structure name


def build_scene(client: int, world: World, texture_dir: Path, texture_size: int = 256) -> SceneBodies:
    """Create the ground and every block of ``world`` in the pybullet ``client``."""
    texture_dir = Path(texture_dir)
    gx, gy = world.ground_size
    ground_col = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=[gx / 2, gy / 2, 0.05], physicsClientId=client
    )
    ground_vis = p.createVisualShape(
        p.GEOM_BOX, halfExtents=[gx / 2, gy / 2, 0.05], rgbaColor=[1, 1, 1, 1], physicsClientId=client
    )
    ground = p.createMultiBody(0.0, ground_col, ground_vis, [0.0, 0.0, -0.05], physicsClientId=client)
    if world.ground_texture:
        path = write_texture(ground_texture(world.seed), texture_dir / "ground.png")
        tex = p.loadTexture(str(path), physicsClientId=client)
        p.changeVisualShape(ground, -1, textureUniqueId=tex, physicsClientId=client)
    else:
        p.changeVisualShape(ground, -1, rgbaColor=[0.55, 0.55, 0.55, 1], physicsClientId=client)

    structure_of: dict[int, str] = {}
    for s_index, structure in enumerate(world.structures):
        for b_index, box in enumerate(structure.boxes):
            body = _block_body(client, box)
            structure_of[body] = structure.name
            seed = structure.seed * 10007 + b_index
            if box.texture == "pattern":
                image = block_texture(seed, box.color, texture_size)
                path = write_texture(image, texture_dir / f"s{s_index}_b{b_index}.png")
                tex = p.loadTexture(str(path), physicsClientId=client)
                p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=client)
            else:
                rgb = box.color if box.color is not None else PALETTE[seed % len(PALETTE)]
                p.changeVisualShape(body, -1, rgbaColor=[*rgb, 1.0], physicsClientId=client)
    return SceneBodies(ground, structure_of)


def _block_body(client: int, box: Box) -> int:
    half = (box.size / 2.0).tolist()
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    return p.createMultiBody(
        0.0, col, vis, box.center.tolist(), _quaternion_yaw(box.yaw), physicsClientId=client
    )


def scene_boxes(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres, half sizes, yaws) of every box :func:`build_scene` creates: the ground, then the blocks."""
    gx, gy = world.ground_size
    centers = [np.array([0.0, 0.0, -0.05])]
    halves = [np.array([gx / 2, gy / 2, 0.05])]
    yaws = [0.0]
    for _, box in world.boxes:
        centers.append(np.asarray(box.center, dtype=float))
        halves.append(np.asarray(box.size, dtype=float) / 2.0)
        yaws.append(float(box.yaw))
    return np.array(centers), np.array(halves), np.array(yaws)
