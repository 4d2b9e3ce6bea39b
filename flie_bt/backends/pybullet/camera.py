"""A RealSense D455 model rendered with PyBullet: z-depth with noise growing with Z², and RGB.

The projection matrix is built from both fields of view (86° x 57° by default), so the pixels are not
square, exactly like :meth:`CameraIntrinsics.from_fov`; PyBullet's ``computeProjectionMatrixFOV`` would
take the vertical FOV and an aspect, and the aspect that keeps both FOVs is tan(α/2)/tan(β/2), not
width/height. Depth comes from the OpenGL buffer d ∈ [0, 1] as z = far·near/(far − (far − near)·d).
Pixels nearer than ``min_range`` (the D455's minimum depth, ~0.4 m) or beyond ``max_range`` are invalid
(0), as the SDK reports them. Rendering costs tens of milliseconds at 848 x 480 with TinyRenderer, so the
backend renders only when a frame is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from flie_bt.perception.camera import CameraIntrinsics

# OpenGL's camera looks along −z with y up; the optical frame looks along +z with y down.
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraParams:
    """D455 depth + colour stream as simulated. Resolution is a parameter so tests can render small."""

    width: int = 848
    height: int = 480
    hfov_deg: float = 86.0
    vfov_deg: float = 57.0
    min_range: float = 0.4  # m: nearer pixels are invalid (0)
    max_range: float = 6.0  # m: farther pixels are invalid (0)
    noise: float = 0.005  # σ(Z) = noise · Z² (m): 2 % at 4 m, the D455's spec
    dropout: float = 0.0  # fraction of valid pixels randomly invalidated
    near: float = 0.05  # m, renderer clip planes
    far: float = 12.0
    rgb: bool = True
    mount_translation: tuple[float, float, float] = (0.12, 0.0, 0.0)  # m, camera centre in the body (FLU)
    mount_pitch_deg: float = 0.0  # downward tilt

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Pinhole intrinsics matching the rendered image."""
        return CameraIntrinsics.from_fov(self.width, self.height, self.hfov_deg, self.vfov_deg)


def projection_matrix(params: CameraParams, half_pixel_shift: bool = False) -> np.ndarray:
    """The 4 x 4 OpenGL projection with both FOVs (row-major; PyBullet wants it transposed, flattened).

    ``half_pixel_shift`` compensates TinyRenderer, which samples each pixel half a pixel off its centre
    (left and down); with it, a TinyRenderer image matches :attr:`CameraParams.intrinsics` exactly
    (measured in tests/test_pybullet_camera.py), as an OpenGL (EGL) image does without it.
    """
    fx = 1.0 / np.tan(np.radians(params.hfov_deg) / 2.0)
    fy = 1.0 / np.tan(np.radians(params.vfov_deg) / 2.0)
    n, f = params.near, params.far
    ox, oy = (1.0 / params.width, 1.0 / params.height) if half_pixel_shift else (0.0, 0.0)
    return np.array(
        [
            [fx, 0.0, ox, 0.0],
            [0.0, fy, oy, 0.0],
            [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def view_matrix(t_world_optical: np.ndarray) -> np.ndarray:
    """The 4 x 4 OpenGL view matrix (world -> GL camera) of an optical-frame camera pose."""
    t_world_gl = np.array(t_world_optical, dtype=float)
    t_world_gl[:3, :3] = t_world_gl[:3, :3] @ _GL_FROM_OPTICAL
    rot, trans = t_world_gl[:3, :3], t_world_gl[:3, 3]
    view = np.eye(4)
    view[:3, :3] = rot.T
    view[:3, 3] = -rot.T @ trans
    return view


def buffer_to_depth(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Linear z-depth (m) from the OpenGL depth buffer."""
    return far * near / (far - (far - near) * buffer)


class D455Camera:
    """Renders depth and RGB frames of the scene in one PyBullet client."""

    def __init__(self, client: int, params: CameraParams = CameraParams(), seed: int = 0) -> None:
        self.client = client
        self.params = params
        self.intrinsics = params.intrinsics
        self._rng = np.random.default_rng(seed)
        self.renderer = p.ER_TINY_RENDERER

    @property
    def renderer(self) -> int:
        """PyBullet renderer flag (``p.ER_TINY_RENDERER`` or ``p.ER_BULLET_HARDWARE_OPENGL``)."""
        return self._renderer

    @renderer.setter
    def renderer(self, value: int) -> None:
        self._renderer = value
        tiny = value == p.ER_TINY_RENDERER
        self._projection = projection_matrix(self.params, half_pixel_shift=tiny).T.ravel().tolist()

    def render(self, t_world_optical: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(depth float32 H x W in metres, 0 = invalid; rgb uint8 H x W x 3 or None) at the true pose."""
        prm = self.params
        _, _, rgba, buffer, _ = p.getCameraImage(
            prm.width,
            prm.height,
            viewMatrix=view_matrix(t_world_optical).T.ravel().tolist(),
            projectionMatrix=self._projection,
            renderer=self.renderer,
            flags=p.ER_NO_SEGMENTATION_MASK,
            shadow=0,
            physicsClientId=self.client,
        )
        buffer = np.asarray(buffer, dtype=np.float32).reshape(prm.height, prm.width)
        depth = buffer_to_depth(buffer, prm.near, prm.far).astype(np.float32)
        depth = self.corrupt(depth)
        rgb = None
        if prm.rgb:
            rgb = np.asarray(rgba, dtype=np.uint8).reshape(prm.height, prm.width, 4)[:, :, :3].copy()
        return depth, rgb

    def corrupt(self, depth: np.ndarray) -> np.ndarray:
        """The sensor's errors on a perfect z-depth image: Z² noise, range limits, dropouts (seeded)."""
        prm = self.params
        valid = (depth >= prm.min_range) & (depth <= prm.max_range)
        if prm.noise > 0:
            noise = self._rng.standard_normal(depth.shape, dtype=np.float32)
            depth = depth + noise * np.float32(prm.noise) * depth * depth
        if prm.dropout > 0:
            valid &= self._rng.random(depth.shape, dtype=np.float32) >= prm.dropout
        return np.where(valid, depth, np.float32(0.0)).astype(np.float32)
