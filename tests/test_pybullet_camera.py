"""The simulated D455: projection with both FOVs, z-depth, Z² noise, range limits, image orientation."""

import math

import numpy as np
import pybullet as p
import pytest

from flie_bt.backends.pybullet.camera import (
    CameraParams,
    D455Camera,
    buffer_to_depth,
    projection_matrix,
    view_matrix,
)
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
