"""Seeded procedural textures and a pinhole "renderer" for the scene-recognition tests (no downloaded data).

A facade is a texture image laid on a plane at a known scale (metres per texel). ``render_view`` projects it
into an 848x480 camera with the D455's 86° x 57° field of view, from a pose given by the offset along the
facade, the standoff distance and a small yaw, as a drone flying along a wall would see it.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

WIDTH, HEIGHT = 848, 480
HFOV_DEG, VFOV_DEG = 86.0, 57.0
METRES_PER_TEXEL = 0.002


def blobs(shape: tuple[int, int], seed: int) -> np.ndarray:
    """Multi-scale Gaussian noise (concrete, stone): no repetition anywhere."""
    rng = np.random.default_rng(seed)
    h, w = shape
    acc = np.zeros((h, w), np.float32)
    for sigma, amplitude in ((24.0, 1.0), (8.0, 0.6), (2.5, 0.35)):
        factor = max(1, int(sigma // 2.5))  # blur coarse octaves at low resolution, then upsample: fast
        small = rng.standard_normal((h // factor + 2, w // factor + 2)).astype(np.float32)
        small = cv2.GaussianBlur(small, (0, 0), sigma / factor)
        noise = cv2.resize(small, (w + 2 * factor, h + 2 * factor), interpolation=cv2.INTER_CUBIC)[:h, :w]
        acc += amplitude * noise / (noise.std() + 1e-9)
    acc = (acc - acc.mean()) / acc.std()
    gray = np.clip(128.0 + 45.0 * acc, 0, 255)
    tint = rng.uniform(0.6, 1.0, 3)
    return np.stack([gray * t for t in tint], axis=-1).astype(np.uint8)


def bricks(
    shape: tuple[int, int], seed: int, brick: tuple[int, int] = (90, 36), mortar: int = 5
) -> np.ndarray:
    """A running-bond brick wall with per-brick colour and grain: strongly periodic geometry."""
    rng = np.random.default_rng(seed)
    h, w = shape
    bw, bh = brick
    img = np.empty((h, w, 3), np.float32)
    img[:] = (200.0, 200.0, 195.0)
    for row in range(h // bh + 1):
        shift = (row % 2) * bw // 2 + int(rng.integers(0, 10))
        for col in range(-1, w // bw + 2):
            x0, y0 = col * bw + shift, row * bh
            colour = np.array([150.0, 70.0, 50.0]) * rng.uniform(0.7, 1.2) + rng.normal(0.0, 12.0, 3)
            cv2.rectangle(img, (x0 + mortar, y0 + mortar), (x0 + bw, y0 + bh), colour.tolist(), -1)
    img += rng.normal(0.0, 10.0, (h, w, 1)).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    return np.clip(img, 0, 255).astype(np.uint8)


def rectangles(shape: tuple[int, int], seed: int) -> np.ndarray:
    """Random coloured rectangles on grey (posters, panels, clutter)."""
    rng = np.random.default_rng(seed)
    h, w = shape
    img = np.full((h, w, 3), 128.0, np.float32)
    for _ in range(h * w // 800):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        a, b = (int(v) for v in rng.integers(4, 40, 2))
        cv2.rectangle(img, (x, y), (x + a, y + b), rng.uniform(0, 255, 3).tolist(), -1)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    return img.astype(np.uint8)


def facade_homography(
    texture_shape: tuple[int, int],
    offset_m: float,
    distance_m: float = 1.0,
    yaw_rad: float = 0.0,
    height_m: float | None = None,
    metres_per_texel: float = METRES_PER_TEXEL,
) -> np.ndarray:
    """Texel -> pixel homography of a camera at ``offset_m`` along the facade, ``distance_m`` from it.

    The facade's texel (u, v) lies at x = u * s, y = v * s on the plane z = 0 (x right, y down); the
    camera sits at (offset_m, height_m, -distance_m), yawed by ``yaw_rad`` about its y axis.
    """
    h, _ = texture_shape
    if height_m is None:
        height_m = 0.5 * h * metres_per_texel
    fx = (WIDTH / 2.0) / math.tan(math.radians(HFOV_DEG) / 2.0)
    fy = (HEIGHT / 2.0) / math.tan(math.radians(VFOV_DEG) / 2.0)
    k = np.array([[fx, 0.0, (WIDTH - 1) / 2.0], [0.0, fy, (HEIGHT - 1) / 2.0], [0.0, 0.0, 1.0]])
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    r = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])  # world -> camera
    centre = np.array([offset_m, height_m, -distance_m])
    plane = np.column_stack([r[:, 0], r[:, 1], -r @ centre])  # [X, Y, 1] on z = 0 -> camera
    scale = np.diag([metres_per_texel, metres_per_texel, 1.0])
    return k @ plane @ scale


def render_view(
    texture: np.ndarray,
    offset_m: float,
    distance_m: float = 1.0,
    yaw_rad: float = 0.0,
    noise_seed: int | None = None,
    noise_sigma: float = 2.0,
) -> np.ndarray:
    """The 848x480 RGB image of ``texture`` seen from the given pose, with optional seeded sensor noise."""
    hom = facade_homography(texture.shape[:2], offset_m, distance_m, yaw_rad)
    view = cv2.warpPerspective(
        texture, hom, (WIDTH, HEIGHT), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )
    if noise_seed is not None:
        view = np.clip(view + noise_sigma * _sensor_noise(noise_seed), 0, 255).astype(np.uint8)
    return view


@functools.cache
def _noise_pool() -> np.ndarray:
    return np.random.default_rng(20240611).standard_normal((2 * HEIGHT, 2 * WIDTH, 3), dtype=np.float32)


def _sensor_noise(seed: int) -> np.ndarray:
    """Unit Gaussian pixel noise for one frame: a seeded window of a fixed pool (drawing fresh is slow)."""
    rng = np.random.default_rng(seed)
    dy, dx = int(rng.integers(0, HEIGHT)), int(rng.integers(0, WIDTH))
    return _noise_pool()[dy : dy + HEIGHT, dx : dx + WIDTH]


def view_width_m(distance_m: float = 1.0) -> float:
    """Width of the facade strip that fills the image at ``distance_m``."""
    return 2.0 * distance_m * math.tan(math.radians(HFOV_DEG) / 2.0)


def loop_strip(
    texture: np.ndarray, perimeter_m: float, metres_per_texel: float = METRES_PER_TEXEL
) -> np.ndarray:
    """A closed inspection loop unrolled: ``perimeter_m`` of facade, then its start again (one view wide).

    Flying along it from the start for ``perimeter_m`` brings the camera back to the first view, as a loop
    around a structure does; the texture must be at least ``perimeter_m`` long.
    """
    length = round(perimeter_m / metres_per_texel)
    wrap = math.ceil(view_width_m() / metres_per_texel) + 16
    if texture.shape[1] < max(length, wrap):
        raise ValueError("texture shorter than the loop")
    return np.concatenate([texture[:, :length], texture[:, :wrap]], axis=1)
