"""The simulated D455: projection with both FOVs, z-depth, Z² noise, range limits, image orientation."""

import math
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import pytest

from flie_bt.backends.pybullet.camera import (
    BoxDepth,
    CameraParams,
    D455Camera,
    buffer_to_depth,
    projection_matrix,
    view_matrix,
)
from flie_bt.backends.pybullet.scene import build_scene, scene_boxes
from flie_bt.backends.pybullet.world import load_world
from flie_bt.perception.camera import optical_pose, rotation_rpy

SMALL = {"width": 212, "height": 120}


@pytest.fixture
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(physicsClientId=c)


def wall(client, x, half=(0.05, 3.0, 3.0), z=0.0):
    """A big box whose -x face is at ``x``, centred on the optical axis of a camera at the origin."""
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    return p.createMultiBody(0, col, vis, [x + half[0], 0.0, z], physicsClientId=client)


def looking_along_x():
    return optical_pose(np.zeros(3), rotation_rpy(0.0, 0.0, 0.0))


def test_projection_keeps_both_fields_of_view():
    prm = CameraParams()
    proj = projection_matrix(prm)
    assert math.degrees(2 * math.atan(1 / proj[0, 0])) == pytest.approx(86.0)
    assert math.degrees(2 * math.atan(1 / proj[1, 1])) == pytest.approx(57.0)
    # Same matrix as PyBullet's own with the aspect that preserves both FOVs (not width / height).
    aspect = math.tan(math.radians(43.0)) / math.tan(math.radians(28.5))
    ref = p.computeProjectionMatrixFOV(57.0, aspect, prm.near, prm.far)
    np.testing.assert_allclose(proj.T.ravel(), ref, rtol=1e-6, atol=1e-7)
    shifted = projection_matrix(prm, half_pixel_shift=True)
    assert shifted[0, 2] == pytest.approx(1 / 848) and shifted[1, 2] == pytest.approx(1 / 480)
    k = prm.intrinsics
    assert math.degrees(k.hfov) == pytest.approx(86.0) and math.degrees(k.vfov) == pytest.approx(57.0)


def test_view_matrix_matches_pybullet_look_at():
    t = optical_pose(np.array([1.0, 2.0, 1.5]), rotation_rpy(0.0, 0.0, 0.7))
    forward = t[:3, 2]
    ref = p.computeViewMatrix([1.0, 2.0, 1.5], (np.array([1.0, 2.0, 1.5]) + forward).tolist(), [0, 0, 1])
    np.testing.assert_allclose(view_matrix(t).T.ravel(), ref, atol=1e-6)


def test_depth_buffer_linearisation():
    near, far = 0.05, 12.0
    z = np.array([0.05, 1.0, 5.0, 12.0])
    d = (far - far * near / z) / (far - near)  # the inverse of the formula
    np.testing.assert_allclose(buffer_to_depth(d, near, far), z)


def test_depth_of_a_face_at_known_distance_within_noise(client):
    wall(client, 2.0)
    cam = D455Camera(client, CameraParams(**SMALL, noise=0.005), seed=3)
    depth, rgb = cam.render(looking_along_x())
    assert rgb.shape == (120, 212, 3) and depth.dtype == np.float32
    valid = depth[depth > 0]
    assert valid.size == depth.size  # the wall fills the view
    assert float(np.mean(valid)) == pytest.approx(2.0, abs=0.003)
    assert float(np.std(valid)) == pytest.approx(0.005 * 2.0**2, rel=0.15)  # σ = c Z²


def test_noise_is_seeded(client):
    wall(client, 2.0)
    a = D455Camera(client, CameraParams(**SMALL), seed=5).render(looking_along_x())[0]
    b = D455Camera(client, CameraParams(**SMALL), seed=5).render(looking_along_x())[0]
    c = D455Camera(client, CameraParams(**SMALL), seed=6).render(looking_along_x())[0]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_pixels_nearer_than_min_range_or_beyond_max_range_are_invalid(client):
    wall(client, 0.3)
    cam = D455Camera(client, CameraParams(**SMALL, noise=0.0))
    depth, _ = cam.render(looking_along_x())
    assert np.all(depth == 0.0)
    far = D455Camera(client, CameraParams(**SMALL, noise=0.0, max_range=0.25))
    assert np.all(far.render(looking_along_x())[0] == 0.0)


def test_box_edges_land_where_the_intrinsics_say(client):
    """A 1.0 x 0.5 m face at 2 m: its edges fall at cx ± fx·0.5/2 and cy ± fy·0.25/2.

    Pixel-exact: TinyRenderer samples half a pixel off the centre, which the projection compensates.
    """
    half = (0.05, 0.5, 0.25)
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    p.createMultiBody(0, col, vis, [2.05, 0.0, 0.0], physicsClientId=client)
    prm = CameraParams(width=424, height=240, noise=0.0)
    depth, _ = D455Camera(client, prm).render(looking_along_x())
    k = prm.intrinsics
    cols = np.nonzero(depth[k.height // 2] > 0)[0]
    rows = np.nonzero(depth[:, k.width // 2] > 0)[0]
    # valid pixels are exactly those whose centre lies inside the projected face
    assert cols.min() == math.ceil(k.cx - k.fx * 0.25) and cols.max() == math.floor(k.cx + k.fx * 0.25)
    assert rows.min() == math.ceil(k.cy - k.fy * 0.125) and rows.max() == math.floor(k.cy + k.fy * 0.125)
    assert np.all(depth[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1] > 0)


def test_image_rows_run_top_down(client):
    """A slab above the optical axis appears in the top rows (row 0 is the top of the image)."""
    wall(client, 2.0, half=(0.05, 3.0, 1.0), z=1.5)  # occupies z in [0.5, 2.5]
    depth, _ = D455Camera(client, CameraParams(**SMALL, noise=0.0)).render(looking_along_x())
    assert np.all(depth[0] > 0) and np.all(depth[-1] == 0)


def test_the_noise_is_drawn_and_combined_as_a_fresh_array_would_be():
    """corrupt() reuses its noise buffer: frame after frame, the same numbers as z + n·c·z·z afresh."""
    prm = CameraParams(**SMALL, noise=0.005, dropout=0.1)
    cam = D455Camera(-1, prm, seed=11)
    rng = np.random.default_rng(11)
    for z0 in (2.0, 5.5):
        depth = np.linspace(0.1, z0 + 1.0, prm.width * prm.height, dtype=np.float32).reshape(prm.height, -1)
        noise = rng.standard_normal(depth.shape, dtype=np.float32)
        expected = depth + noise * np.float32(prm.noise) * depth * depth
        valid = (depth >= prm.min_range) & (depth <= prm.max_range)
        valid &= rng.random(depth.shape, dtype=np.float32) >= prm.dropout
        np.testing.assert_array_equal(cam.corrupt(depth), np.where(valid, expected, np.float32(0.0)))


def _ring_poses(world, radius: float, heights=(0.6, 1.2)):
    """Camera poses round the first structure, looking at its centre (roll-free)."""
    lo, hi = world.structures[0].bounds
    centre = (lo + hi) / 2.0
    poses = []
    for i, yaw in enumerate(np.linspace(0.0, 2.0 * np.pi, 5, endpoint=False)):
        position = centre + radius * np.array([math.cos(yaw), math.sin(yaw), 0.0])
        position[2] = heights[i % len(heights)]
        poses.append(optical_pose(position, rotation_rpy(0.0, 0.1 * (i % 2), yaw + math.pi)))
    return poses


def test_geometry_depth_equals_the_rasterisers_on_a_shipped_world(tmp_path):
    """BoxDepth against TinyRenderer at the D455's 848 x 480 on missions/worlds/single_structure.yaml.

    Away from depth edges every valid pixel agrees within 1 mm (measured: median ~3 µm, 99th percentile
    ~60 µm, the float depth buffer's quantisation); pixels that differ more all lie within a pixel of an
    edge (a pixel centre on either side of a silhouette), and are few.
    """
    world = load_world(Path(__file__).resolve().parents[1] / "missions" / "worlds" / "single_structure.yaml")
    client = p.connect(p.DIRECT)
    try:
        build_scene(client, world, tmp_path)
        prm = CameraParams(noise=0.0)
        raster = D455Camera(client, prm)
        geometry = BoxDepth(prm, *scene_boxes(world))
        lo, hi = world.structures[0].bounds
        for pose in _ring_poses(world, radius=1.0 + float(np.max(hi - lo)) / 2.0):
            ray_cast = geometry.depth(pose)
            assert ray_cast.shape == (480, 848) and ray_cast.dtype == np.float32
            truth = raster.render(pose)[0]
            cast = raster.corrupt(ray_cast)  # the same range limits (no noise)
            valid = (truth > 0) | (cast > 0)
            assert valid.mean() > 0.3  # the structure and the ground fill much of the view
            wrong = valid & (np.abs(truth - cast) > 1e-3)
            z = np.where(truth > 0, truth, prm.far)
            edge = np.zeros_like(valid)
            edge[:, 1:] |= np.abs(np.diff(z, axis=1)) > 0.02
            edge[1:, :] |= np.abs(np.diff(z, axis=0)) > 0.02
            edge = cv2.dilate(edge.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            assert not np.any(wrong & ~edge)
            assert wrong.sum() <= 0.01 * valid.sum()
    finally:
        p.disconnect(physicsClientId=client)


def test_frames_without_rgb_take_their_depth_from_the_geometry(client):
    """With the scene's boxes and rgb off, render() ray-casts; the noise stream is the same."""
    body = wall(client, 2.0)
    boxes = (np.array([[2.05, 0.0, 0.0]]), np.array([[0.05, 3.0, 3.0]]), np.array([0.0]))
    prm = CameraParams(**SMALL, rgb=False)
    cast = D455Camera(client, prm, seed=4, geometry=BoxDepth(prm, *boxes))
    raster = D455Camera(client, prm, seed=4)
    for _ in range(2):
        a, rgb_a = cast.render(looking_along_x())
        b, rgb_b = raster.render(looking_along_x())
        assert rgb_a is None and rgb_b is None
        np.testing.assert_allclose(a, b, atol=2e-4)
    # the wall moved out of range: the rasteriser sees nothing, the (unchanged) geometry still the wall
    p.resetBasePositionAndOrientation(body, [7.05, 0.0, 0.0], [0, 0, 0, 1], physicsClientId=client)
    assert np.all(raster.render(looking_along_x())[0] == 0) and np.all(cast.render(looking_along_x())[0] > 0)
