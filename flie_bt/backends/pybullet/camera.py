"""A RealSense D455 model rendered with PyBullet: z-depth with noise growing with Z², and RGB.

The projection matrix is built from both fields of view (86° x 57° by default), so the pixels are not
square, exactly like :meth:`CameraIntrinsics.from_fov`; PyBullet's ``computeProjectionMatrixFOV`` would
take the vertical FOV and an aspect, and the aspect that keeps both FOVs is tan(α/2)/tan(β/2), not
width/height. Depth comes from the OpenGL buffer d ∈ [0, 1] as z = far·near/(far − (far − near)·d).
Pixels nearer than ``min_range`` (the D455's minimum depth, ~0.4 m) or beyond ``max_range`` are invalid
(0), as the SDK reports them. Rendering costs ~0.1 s of CPU at 848 x 480 with TinyRenderer (as much with
the EGL plugin on Mesa's llvmpipe), so the backend renders only when a frame is asked for, takes the
frame's depth from the world's boxes (:class:`BoxDepth`, ~1/7 of the cost) and rasterises its RGB only
when something reads it (:meth:`D455Camera.colour`, from the capture's matrices: scene recognition's
frames, a few a loop).
"""

from __future__ import annotations

import math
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
    # "geometry": the depth is ray-cast from the world's boxes (BoxDepth) at capture and the RGB is
    # rasterised on its first read (SensorFrame.rgb: scene recognition's frames); "raster": one
    # rasteriser pass gives both at capture, for every frame (the previous path, ~7x the depth's cost).
    depth_source: str = "geometry"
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

    def __init__(
        self,
        client: int,
        params: CameraParams = CameraParams(),
        seed: int = 0,
        geometry: BoxDepth | None = None,
    ) -> None:
        self.client = client
        self.params = params
        self.intrinsics = params.intrinsics
        self._rng = np.random.default_rng(seed)
        self._noise: np.ndarray | None = None  # the noise buffer, reused frame after frame
        #: The scene's boxes for depth without the rasteriser (frames without RGB); None: rasterise.
        self.geometry = geometry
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
        """(depth float32 H x W in metres, 0 = invalid; rgb uint8 H x W x 3 or None) at the true pose.

        Without RGB and with the scene's boxes given, the depth is ray-cast from them (:meth:`depth`);
        otherwise the rasteriser's one pass gives both (``depth_source: raster``, the previous path).
        """
        prm = self.params
        if not prm.rgb and self.geometry is not None:
            return self.depth(t_world_optical), None
        rgba, buffer = self._raster(t_world_optical)
        depth = self.corrupt(buffer_to_depth(buffer, prm.near, prm.far))
        return depth, (_rgb(rgba, prm) if prm.rgb else None)

    def depth(self, t_world_optical: np.ndarray) -> np.ndarray:
        """The noisy depth ray-cast from the scene's boxes (:class:`BoxDepth`, ~1/7 of the rasteriser)."""
        if self.geometry is None:
            raise ValueError("D455Camera.depth needs the scene's boxes (geometry)")
        return self.corrupt(self.geometry.depth(t_world_optical))

    def colour(self, t_world_optical: np.ndarray) -> np.ndarray:
        """The RGB image alone (one rasteriser pass; draws no noise): :meth:`render`'s image, bit for bit,
        whenever the scene is as it was (the same pass, the same matrices)."""
        return _rgb(self._raster(t_world_optical)[0], self.params)

    def _raster(self, t_world_optical: np.ndarray) -> tuple[object, np.ndarray]:
        """(RGBA buffer as PyBullet returns it, depth buffer H x W float32) of one rasteriser pass."""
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
        return rgba, np.asarray(buffer, dtype=np.float32).reshape(prm.height, prm.width)

    def corrupt(self, depth: np.ndarray) -> np.ndarray:
        """The sensor's errors on a perfect z-depth image: Z² noise, range limits, dropouts (seeded).

        The noise is drawn into a buffer kept between frames and combined in place (the same numbers,
        in the same order, as a fresh array would get); only the returned image is new.
        """
        prm = self.params
        depth = np.asarray(depth, dtype=np.float32)
        valid = (depth >= prm.min_range) & (depth <= prm.max_range)
        out = np.empty_like(depth)
        if prm.noise > 0:
            if self._noise is None or self._noise.shape != depth.shape:
                self._noise = np.empty(depth.shape, dtype=np.float32)
            noise = self._rng.standard_normal(dtype=np.float32, out=self._noise)
            np.multiply(noise, np.float32(prm.noise), out=out)
            out *= depth
            out *= depth
            out += depth
        else:
            out[...] = depth
        if prm.dropout > 0:
            valid &= self._rng.random(depth.shape, dtype=np.float32) >= prm.dropout
        out[~valid] = 0.0
        return out


class BoxDepth:
    """Exact z-depth of a scene of boxes (yaw only), ray-cast in numpy: the rasteriser's depth without it.

    Every body the generated worlds hold is a box. A box is convex, so a ray hits it, if at all, on one
    of the (at most three) faces that face the camera; each such face is intersected analytically over
    the image rectangle it projects into. The ray of pixel (u, v) is ((u - cx)/fx, (v - cy)/fy, 1) in
    the optical frame, so its parameter at a hit is the z-depth itself, and each of its components in a
    box's frame is a sum of a column term and a row term (no per-pixel matrix product). The faces'
    image rectangles are found for all faces at once, and each face's hit test runs in place. As the
    rasteriser does: a hit counts from ``near`` on (nearer geometry is clipped; nearer than
    ``min_range`` is invalid anyway), faces seen from behind are not hit (culled), and pixels with no
    hit or beyond ``far`` get ``far`` (a cleared depth buffer). The boxes are the world's (ground and
    blocks, :func:`~flie_bt.backends.pybullet.scene.scene_boxes`); the vehicle is left out, as its own
    camera sits inside its box and the rasteriser culls those faces too. Measured on the shipped worlds
    (``benchmarks/rendering.py``): within the depth buffer's quantisation (p99 < 0.1 mm) but for pixel
    centres either side of a silhouette, at ~1/6 of TinyRenderer's CPU time.
    """

    def __init__(self, params: CameraParams, centers: np.ndarray, half_sizes: np.ndarray, yaws: np.ndarray):
        self.params = params
        self._k = k = params.intrinsics
        self._centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        self._half = np.asarray(half_sizes, dtype=float).reshape(-1, 3)
        c, s = np.cos(yaws), np.sin(yaws)
        self._rot = np.zeros((len(self._centers), 3, 3))  # world-from-box
        self._rot[:, 0, 0], self._rot[:, 0, 1], self._rot[:, 1, 0], self._rot[:, 1, 1] = c, -s, s, c
        self._rot[:, 2, 2] = 1.0
        self._u = ((np.arange(params.width) - k.cx) / k.fx).astype(np.float32)
        self._v = ((np.arange(params.height) - k.cy) / k.fy).astype(np.float32)

    def depth(self, t_world_optical: np.ndarray) -> np.ndarray:
        """float32 H x W z-depth (m) at the camera pose ``t_world_optical``; ``far`` where nothing is hit."""
        prm = self.params
        rot_wo, origin = t_world_optical[:3, :3], t_world_optical[:3, 3]
        z = np.full((prm.height, prm.width), np.inf, dtype=np.float32)
        faces = []  # (camera centre in the box frame, optical-from-box rotation, half sizes, axis, sign)
        for center, half, rot in zip(self._centers, self._half, self._rot, strict=True):
            o = (origin - center) @ rot  # camera centre in the box frame
            rot_ob = rot_wo.T @ rot  # optical-from-box: row i of it maps ray component i
            for axis in range(3):
                if abs(o[axis]) <= half[axis]:
                    continue  # both faces on this axis are seen from behind (or edge-on)
                faces.append((o, rot_ob, half, axis, 1.0 if o[axis] > 0 else -1.0))
        for face, rect in zip(faces, self._rects(faces), strict=True):
            if rect is not None:
                self._face(z, *face, rect)
        z[z > prm.far] = prm.far
        return z

    def _rects(self, faces: list[tuple[np.ndarray, np.ndarray, np.ndarray, int, float]]) -> list:
        """The image rectangle (u0, u1, v0, v1) each face projects into, or None (not in view).

        All faces at once: their corners (box frame), in the optical frame, projected; a face reaching
        in front of the near plane is clipped there first (Sutherland-Hodgman, one by one: few are).
        """
        if not faces:
            return []
        prm, k = self.params, self._k
        o = np.array([f[0] for f in faces])
        rot_ob = np.array([f[1] for f in faces])
        axes = np.array([f[3] for f in faces])
        scale = np.array([f[2] for f in faces])
        scale[np.arange(len(faces)), axes] *= np.array([f[4] for f in faces])
        corners = _FACE_CORNERS[axes] * scale[:, None, :]  # (F, 4, 3), box frame, in order round the face
        cam = np.matmul(corners - o[:, None, :], rot_ob.transpose(0, 2, 1))  # (F, 4, 3), optical frame
        front = np.all(cam[:, :, 2] >= prm.near, axis=1)
        rects: list = []
        with np.errstate(divide="ignore", invalid="ignore"):
            us = k.fx * cam[:, :, 0] / cam[:, :, 2] + k.cx
            vs = k.fy * cam[:, :, 1] / cam[:, :, 2] + k.cy
        for i in range(len(faces)):
            if front[i]:
                u, v = us[i], vs[i]
            else:
                clipped = _clip_near(cam[i], prm.near)
                if len(clipped) == 0:
                    rects.append(None)
                    continue
                u = k.fx * clipped[:, 0] / clipped[:, 2] + k.cx
                v = k.fy * clipped[:, 1] / clipped[:, 2] + k.cy
                cam_z = clipped[:, 2]
            if np.all((cam[i, :, 2] if front[i] else cam_z) > prm.far):
                rects.append(None)
                continue
            u0, u1 = max(math.floor(u.min()), 0), min(math.ceil(u.max()) + 1, prm.width)
            v0, v1 = max(math.floor(v.min()), 0), min(math.ceil(v.max()) + 1, prm.height)
            rects.append((u0, u1, v0, v1) if u0 < u1 and v0 < v1 else None)
        return rects

    def _face(
        self,
        z: np.ndarray,
        o: np.ndarray,
        rot_ob: np.ndarray,
        half: np.ndarray,
        axis: int,
        sign: float,
        rect: tuple[int, int, int, int],
    ) -> None:
        """Min into ``z`` the hits on one face (x_axis = sign * half_axis, box frame) in its image
        rectangle ``rect`` (u0, u1, v0, v1). ``o`` is the camera centre in the box frame, ``rot_ob`` the
        optical-from-box rotation.
        """
        prm = self.params
        others = [j for j in range(3) if j != axis]
        u0, u1, v0, v1 = rect
        u, v = self._u[None, u0:u1], self._v[v0:v1, None]
        f32 = np.float32

        def component(j: int) -> np.ndarray:
            return f32(rot_ob[0, j]) * u + (f32(rot_ob[1, j]) * v + f32(rot_ob[2, j]))

        t = component(axis)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(f32(sign * half[axis] - o[axis]), t, out=t)
        hit = t >= prm.near
        for j in others:  # in place, the same numbers: |o_j + t c_j| <= half_j
            c = component(j)
            c *= t
            c += f32(o[j])
            np.abs(c, out=c)
            hit &= c <= f32(half[j])
        sub = z[v0:v1, u0:u1]
        np.minimum(sub, t, out=sub, where=hit)


def _face_corners() -> np.ndarray:
    """(3, 4, 3): per axis, a face's corners in units of the half sizes, in order round the face."""
    out = np.zeros((3, 4, 3))
    for axis in range(3):
        others = [j for j in range(3) if j != axis]
        out[axis, :, axis] = 1.0
        out[axis, :, others[0]] = [-1, 1, 1, -1]
        out[axis, :, others[1]] = [-1, -1, 1, 1]
    return out


_FACE_CORNERS = _face_corners()


def _rgb(rgba: object, params: CameraParams) -> np.ndarray:
    """uint8 H x W x 3 from PyBullet's RGBA buffer."""
    return np.asarray(rgba, dtype=np.uint8).reshape(params.height, params.width, 4)[:, :, :3].copy()


def _clip_near(polygon: np.ndarray, near: float) -> np.ndarray:
    """The part of a convex polygon (N x 3, optical frame, in order) with z >= near (Sutherland-Hodgman)."""
    inside = polygon[:, 2] >= near
    if inside.all() or not inside.any():
        return polygon if inside.all() else polygon[:0]
    out = []
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        if inside[i]:
            out.append(a)
        if inside[i] != inside[(i + 1) % len(polygon)]:
            out.append(a + (near - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out)
