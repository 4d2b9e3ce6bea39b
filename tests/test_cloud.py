"""Tests of flie_bt.perception.cloud against hand-worked numbers and a literal reference pipeline.

Every ``test_filter_frame_*`` runs twice: on the compiled kernel and on the numpy path (the fallback
without a C compiler)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from flie_bt.perception import cloud, kernels
from flie_bt.perception.camera import CameraIntrinsics, optical_pose, rotation_rpy
from flie_bt.perception.cloud import (
    FilterParams,
    _filter,
    _geometry,
    _ground_rows,
    cluster_points,
    depth_to_points,
    filter_frame,
    nearest_point,
    voxel_downsample,
)

# A tiny camera whose ray slopes are easy to work by hand:
#   a_u = (u - 3.5) / 4 = -0.875, -0.625, ..., 0.875 for u = 0..7
#   b_v = (v - 2.5) / 4 = -0.625, -0.375, ..., 0.625 for v = 0..5
SMALL = CameraIntrinsics(width=8, height=6, fx=4.0, fy=4.0, cx=3.5, cy=2.5)


def pytest_generate_tests(metafunc):
    if metafunc.function.__name__.startswith("test_filter_frame"):
        metafunc.parametrize("filter_path", ["kernel", "numpy"], indirect=True)


@pytest.fixture(autouse=True)
def filter_path(request, monkeypatch):
    """``kernel``: filter_frame runs the C kernel; ``numpy``: it runs the numpy path."""
    path = getattr(request, "param", None)
    if path == "kernel" and kernels.library() is None:
        pytest.skip("no working C compiler on this machine")
    if path == "numpy":
        monkeypatch.setattr(cloud.kernels, "library", lambda: None)
    return path


def level_pose(x: float = 0.0, y: float = 0.0, height: float = 1.0, yaw: float = 0.0) -> np.ndarray:
    """Camera on a level MAV: optical z = world forward, optical x = world right, optical y = down."""
    return optical_pose(np.array([x, y, height]), rotation_rpy(0.0, 0.0, yaw))


def nan_image(camera: CameraIntrinsics = SMALL) -> np.ndarray:
    return np.full((camera.height, camera.width), np.nan, dtype=np.float32)


def reference_filter(
    depth: np.ndarray, camera: CameraIntrinsics, transform: np.ndarray, params: FilterParams
) -> np.ndarray:
    """The filter written the obvious way: every point, every bound, then voxels, then the world."""
    points = depth_to_points(depth, camera, params.stride)
    world = points @ transform[:3, :3].T + transform[:3, 3]
    keep = (
        (points[:, 2] >= params.min_range)
        & (points[:, 2] <= params.max_range)
        & (np.abs(points[:, 0]) <= params.lateral_limit)
        & (world[:, 2] > params.ground_mask)
    )
    voxels = voxel_downsample(points[keep], params.voxel_size)
    return voxels @ transform[:3, :3].T + transform[:3, 3]


# ---------------------------------------------------------------------------------------------
# depth_to_points


def test_depth_to_points_hand_worked_pixels():
    depth = nan_image()
    depth[0, 0] = 1.0  # x = (0 - 3.5) / 4 * 1 = -0.875, y = (0 - 2.5) / 4 * 1 = -0.625
    depth[2, 3] = 2.0  # x = -0.125 * 2 = -0.25,       y = -0.125 * 2 = -0.25
    depth[5, 7] = 0.5  # x = 0.875 * 0.5 = 0.4375,     y = 0.625 * 0.5 = 0.3125
    points = depth_to_points(depth, SMALL)
    np.testing.assert_allclose(
        points,
        [[-0.875, -0.625, 1.0], [-0.25, -0.25, 2.0], [0.4375, 0.3125, 0.5]],
        rtol=0,
        atol=1e-12,
    )


def test_depth_to_points_asymmetric_intrinsics():
    camera = CameraIntrinsics(width=3, height=2, fx=2.0, fy=5.0, cx=0.5, cy=1.5)
    depth = np.array([[0.0, 0.0, 3.0], [4.0, 0.0, 0.0]])
    # (u=2, v=0, z=3): x = 1.5 / 2 * 3 = 2.25, y = -1.5 / 5 * 3 = -0.9
    # (u=0, v=1, z=4): x = -0.5 / 2 * 4 = -1.0, y = -0.5 / 5 * 4 = -0.4
    np.testing.assert_allclose(depth_to_points(depth, camera), [[2.25, -0.9, 3.0], [-1.0, -0.4, 4.0]])


def test_depth_to_points_drops_invalid_depths():
    depth = nan_image()
    depth[1, 1:6] = [np.inf, -np.inf, 0.0, -1.0, 1.25]
    points = depth_to_points(depth, SMALL)
    assert points.shape == (1, 3)
    np.testing.assert_allclose(points[0], [(5 - 3.5) / 4 * 1.25, (1 - 2.5) / 4 * 1.25, 1.25])


def test_depth_to_points_stride_keeps_true_pixel_coordinates():
    depth = np.ones((SMALL.height, SMALL.width))
    points = depth_to_points(depth, SMALL, stride=2)
    assert points.shape == (3 * 4, 3)
    np.testing.assert_allclose(np.unique(points[:, 0]), [-0.875, -0.375, 0.125, 0.625])
    np.testing.assert_allclose(np.unique(points[:, 1]), [-0.625, -0.125, 0.375])


def test_depth_to_points_rejects_bad_input():
    with pytest.raises(ValueError):
        depth_to_points(np.ones((5, 8)), SMALL)
    with pytest.raises(ValueError):
        depth_to_points(np.ones((6, 8)), SMALL, stride=0)


# ---------------------------------------------------------------------------------------------
# FilterParams


def test_filter_params_defaults_are_the_papers():
    p = FilterParams()
    assert (p.min_range, p.max_range, p.lateral_limit, p.ground_mask) == (0.5, 1.5, 1.0, 0.2)
    assert p.voxel_size == 0.05 and p.stride == 1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"min_range": -0.1},
        {"max_range": 0.4},
        {"max_range": math.inf},
        {"lateral_limit": 0.0},
        {"ground_mask": math.nan},
        {"voxel_size": 0.0},
        {"stride": 0},
        {"stride": 1.5},
    ],
)
def test_filter_params_rejects_nonsense(kwargs):
    with pytest.raises(ValueError):
        FilterParams(**kwargs)


# ---------------------------------------------------------------------------------------------
# filter_frame on a hand-built depth image

# Camera 1 m up, level, looking along world +x: world = (z, -x, 1 - y) for optical (x, y, z).
HAND_PIXELS = {
    # (v, u): (depth, kept?, why)
    (2, 4): (1.0, True, "inside: x=0.125 y=-0.125"),
    (2, 3): (0.49, False, "nearer than min_range"),
    (2, 2): (0.5, True, "min_range is inclusive: x=-0.1875 y=-0.0625"),
    (2, 5): (1.5, True, "max_range is inclusive: x=0.5625 y=-0.1875"),
    (2, 6): (1.51, False, "beyond max_range"),
    (3, 7): (1.2, False, "lateral: x = 0.875 * 1.2 = 1.05 > 1"),
    (3, 0): (1.1, True, "lateral: x = -0.9625 inside"),
    (4, 7): (1.14, True, "lateral: x = 0.9975 inside, world z = 1 - 0.4275"),
    (5, 3): (1.3, False, "ground: world z = 1 - 0.625 * 1.3 = 0.1875 <= 0.2"),
    (5, 4): (1.2, True, "above ground: world z = 1 - 0.75 = 0.25"),
    (0, 0): (np.nan, False, "NaN"),
    (0, 1): (np.inf, False, "+Inf"),
    (0, 2): (-np.inf, False, "-Inf"),
    (0, 3): (0.0, False, "no return"),
    (0, 4): (-1.0, False, "negative"),
}

HAND_SURVIVORS_WORLD = np.array(
    [
        # world = (z, -x, 1 - y)
        [1.0, -0.125, 1.125],  # (2, 4)
        [0.5, 0.1875, 1.0625],  # (2, 2)
        [1.5, -0.5625, 1.1875],  # (2, 5)
        [1.1, 0.9625, 0.8625],  # (3, 0)
        [1.14, -0.9975, 0.5725],  # (4, 7)
        [1.2, -0.15, 0.25],  # (5, 4)
    ]
)


def hand_depth() -> np.ndarray:
    depth = nan_image()
    for (v, u), (z, _, _) in HAND_PIXELS.items():
        depth[v, u] = z
    return depth


def sort_rows(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])]


def test_filter_frame_keeps_exactly_the_hand_worked_survivors():
    cloud = filter_frame(hand_depth(), SMALL, level_pose())
    assert cloud.shape == HAND_SURVIVORS_WORLD.shape
    np.testing.assert_allclose(sort_rows(cloud), sort_rows(HAND_SURVIVORS_WORLD), atol=1e-6)


def test_filter_frame_each_bound_is_a_parameter():
    depth = hand_depth()
    # A longer range admits the 1.51 m pixel: x = 0.625 * 1.51 = 0.94375, y = -0.125 * 1.51.
    far = filter_frame(depth, SMALL, level_pose(), FilterParams(max_range=2.0))
    assert len(far) == len(HAND_SURVIVORS_WORLD) + 1
    assert np.any(np.all(np.isclose(far, [1.51, -0.94375, 1.18875]), axis=1))
    # A wider lateral limit admits the x = 1.05 pixel.
    wide = filter_frame(depth, SMALL, level_pose(), FilterParams(lateral_limit=1.1))
    assert len(wide) == len(HAND_SURVIVORS_WORLD) + 1
    # A lower ground mask admits the world z = 0.1875 pixel; a higher one drops z = 0.25.
    low = filter_frame(depth, SMALL, level_pose(), FilterParams(ground_mask=0.1))
    assert len(low) == len(HAND_SURVIVORS_WORLD) + 1
    high = filter_frame(depth, SMALL, level_pose(), FilterParams(ground_mask=0.3))
    assert len(high) == len(HAND_SURVIVORS_WORLD) - 1
    # A nearer min_range admits the 0.49 m pixel.
    near = filter_frame(depth, SMALL, level_pose(), FilterParams(min_range=0.4))
    assert len(near) == len(HAND_SURVIVORS_WORLD) + 1


def test_filter_frame_voxel_centroid_hand_worked():
    depth = nan_image()
    depth[2, 4] = 1.0  # optical (0.125, -0.125, 1.0)
    depth[2, 5] = 1.1  # optical (0.4125, -0.1375, 1.1): same 0.5 m voxel (0, -1, 2)
    depth[4, 4] = 1.2  # optical (0.15, 0.45, 1.2): voxel (0, 0, 2)
    cloud = filter_frame(depth, SMALL, level_pose(), FilterParams(voxel_size=0.5))
    expected = np.array(
        [
            [1.05, -0.26875, 1.0 + 0.13125],  # centroid (0.26875, -0.13125, 1.05) -> world
            [1.2, -0.15, 1.0 - 0.45],
        ]
    )
    np.testing.assert_allclose(sort_rows(cloud), sort_rows(expected), atol=1e-6)


def test_filter_frame_rotated_translated_camera():
    depth = nan_image()
    depth[2, 4] = 1.0  # optical (0.125, -0.125, 1.0)
    # MAV at (1, 2, 3) facing world +y (yaw 90 deg): forward = +y, right = +x, down = -z.
    cloud = filter_frame(depth, SMALL, level_pose(1.0, 2.0, 3.0, yaw=math.pi / 2))
    np.testing.assert_allclose(cloud, [[1.125, 3.0, 3.125]], atol=1e-6)
    # Facing world -x (yaw 180 deg): forward = -x, right = +y.
    cloud = filter_frame(depth, SMALL, level_pose(1.0, 2.0, 3.0, yaw=math.pi))
    np.testing.assert_allclose(cloud, [[0.0, 2.125, 3.125]], atol=1e-6)
    # Pitched 90 deg nose-down at 3 m: forward = world -z, right = world -y, image down = world -x.
    down = optical_pose(np.array([1.0, 2.0, 3.0]), rotation_rpy(0.0, math.pi / 2, 0.0))
    cloud = filter_frame(depth, SMALL, down)
    np.testing.assert_allclose(cloud, [[1.0 + 0.125, 2.0 - 0.125, 3.0 - 1.0]], atol=1e-6)


@pytest.mark.parametrize("height", [1.0, 0.45])
def test_filter_frame_camera_looking_at_the_floor_gives_an_empty_cloud(height):
    # Looking straight down at the floor: every point has world z = 0 <= 0.2. At 1 m the ground plane
    # cuts the range window (tested per pixel); at 0.45 m every row is rejected from the pose alone.
    down = optical_pose(np.array([0.0, 0.0, height]), rotation_rpy(0.0, math.pi / 2, 0.0))
    depth = np.full((SMALL.height, SMALL.width), height, dtype=np.float32)
    depth[0, 0] = 1.0  # world z = height - 1 < 0 too
    cloud = filter_frame(depth, SMALL, down)
    assert cloud.shape == (0, 3)
    assert nearest_point(cloud, np.zeros(3)) is None
    # The same depth image seen by a level camera is a wall in front of it, and is kept.
    if height == 1.0:
        assert len(filter_frame(depth, SMALL, level_pose(height=height))) > 0


def test_filter_frame_all_invalid_gives_an_empty_cloud():
    assert filter_frame(nan_image(), SMALL, level_pose()).shape == (0, 3)


def test_filter_frame_rejects_bad_shapes():
    with pytest.raises(ValueError):
        filter_frame(np.ones((6, 7)), SMALL, level_pose())
    with pytest.raises(ValueError):
        filter_frame(np.ones((6, 8)), SMALL, np.eye(3))


# A camera with dyadic ray slopes and leaf: every product in both pipelines is exact, so the fast
# float32 filter and the float64 reference must agree voxel for voxel.
DYADIC = CameraIntrinsics(width=16, height=12, fx=8.0, fy=8.0, cx=7.5, cy=5.5)


@pytest.mark.parametrize("seed", range(12))
def test_filter_frame_equals_the_literal_pipeline(seed):
    rng = np.random.default_rng(seed)
    depth = rng.integers(16, 130, size=(DYADIC.height, DYADIC.width)) / 64.0  # 0.25 .. 2.02 m
    # Smooth patches so that voxels hold several pixels, plus invalid pixels of every kind.
    depth[:4, :6] = rng.integers(60, 66) / 64.0
    invalid = rng.random(depth.shape)
    depth[invalid < 0.05] = np.nan
    depth[(invalid >= 0.05) & (invalid < 0.08)] = 0.0
    depth[(invalid >= 0.08) & (invalid < 0.1)] = np.inf
    roll, pitch, yaw = rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 1.2), rng.uniform(-math.pi, math.pi)
    transform = optical_pose(
        rng.uniform(-2, 2, 3) * [1, 1, 0] + [0, 0, rng.uniform(0.2, 1.5)], rotation_rpy(roll, pitch, yaw)
    )
    params = FilterParams(voxel_size=0.0625, lateral_limit=rng.choice([0.5, 1.0]))
    fast = filter_frame(depth.astype(np.float32), DYADIC, transform, params)
    slow = reference_filter(depth, DYADIC, transform, params)
    assert fast.shape == slow.shape
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)


@pytest.mark.parametrize("stride", [2, 3])
def test_filter_frame_stride_equals_the_literal_pipeline(stride):
    rng = np.random.default_rng(stride)
    depth = rng.integers(30, 100, size=(DYADIC.height, DYADIC.width)) / 64.0
    params = FilterParams(voxel_size=0.125, stride=stride)
    transform = level_pose(height=0.9)
    fast = filter_frame(depth, DYADIC, transform, params)
    slow = reference_filter(depth, DYADIC, transform, params)
    assert fast.shape == slow.shape and len(fast) > 0
    np.testing.assert_allclose(fast, slow, atol=1e-9)


def test_filter_frame_fine_voxels_use_the_sorting_path():
    # 1 mm voxels over the default range are ~10^8 bins: the sparse path must give the same cloud.
    rng = np.random.default_rng(7)
    depth = rng.integers(32, 96, size=(DYADIC.height, DYADIC.width)) / 64.0
    params = FilterParams(voxel_size=1.0 / 1024.0)
    transform = level_pose()
    fast = filter_frame(depth, DYADIC, transform, params)
    slow = reference_filter(depth, DYADIC, transform, params)
    assert fast.shape == slow.shape
    np.testing.assert_allclose(fast, slow, atol=1e-9)


def test_filter_frame_full_size_frame_matches_reference():
    # A D455-sized frame of a noisy wall at the 1 m standoff (the case where voxel keys flicker).
    camera = CameraIntrinsics.from_fov(848, 480, 86.0, 57.0)
    rng = np.random.default_rng(3)
    depth = (1.0 + rng.normal(0.0, 0.004, (480, 848))).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = np.nan
    transform = optical_pose(np.array([0.0, 0.0, 1.0]), rotation_rpy(0.03, -0.02, 0.4))
    fast = filter_frame(depth, camera, transform)
    slow = reference_filter(depth, camera, transform, FilterParams())
    # float32 vs float64: a handful of points sitting within ~1e-7 of a voxel face may switch voxel.
    assert abs(len(fast) - len(slow)) <= 2
    assert len(fast) > 500
    dist = np.sqrt(((fast[:, None, :] - slow[None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert np.mean(dist < 1e-5) > 0.99
    assert dist.max() < 0.1


@pytest.mark.parametrize("stride", [1, 2])
def test_filter_frame_scatter_order_equals_image_order_on_a_noisy_frame(stride):
    # Pixels are scatter-added in a permuted column order (speed only): the cloud must be the one the
    # image-order pass gives, voxel for voxel, up to float64 summation order.
    camera = CameraIntrinsics.from_fov(848, 480, 86.0, 57.0)
    rng = np.random.default_rng(11)
    depth = (1.0 + rng.normal(0.0, 0.002, (480, 848))).astype(np.float32)  # flickers across z = 1 m
    depth[:, 600:] = rng.uniform(0.3, 2.0, (480, 248))  # in and out of range
    depth[rng.random(depth.shape) < 0.05] = np.nan
    depth[rng.random(depth.shape) < 0.02] = 0.0
    transform = optical_pose(np.array([0.0, 0.0, 0.9]), rotation_rpy(0.05, 0.2, 0.3))
    params = FilterParams(stride=stride)
    assert _geometry(camera, params).block > 1
    image_order = _geometry(camera, params, block=1)
    z = depth[::stride, ::stride]
    slow = _filter(
        z, image_order, transform[:3, :3], transform[:3, 3], params, image_order.workspace.buffers(False)
    )
    fast = filter_frame(depth, camera, transform, params)
    assert fast.shape == slow.shape and len(fast) > 500
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-8)
    position = np.array([0.0, 0.0, 0.9])
    np.testing.assert_array_equal(nearest_point(fast, position), nearest_point(slow, position))


D455 = CameraIntrinsics.from_fov(848, 480, 86.0, 57.0)


def noisy_frame(kind: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A D455-sized depth frame with z^2 noise (2 mm at 1 m), dropouts (NaN), no returns (0) and
    specular holes, and a camera pose whose ground mask cuts some rows pixel by pixel. ``face``: a wall
    on the 1 m voxel face with a protrusion at 0.8 m; ``clutter``: 30 boxes at 0.3-4 m over a floor."""
    h, w = D455.height, D455.width
    if kind == "face":
        depth = np.full((h, w), 1.0)
        depth[150:330, 300:500] = 0.8
        pose = optical_pose(np.array([0.0, 0.0, 0.7]), rotation_rpy(0.0, 0.15, 0.0))
    else:
        depth = np.broadcast_to(np.linspace(4.0, 0.6, h)[:, None], (h, w)).copy()  # the floor
        for _ in range(30):
            v0, u0 = rng.integers(0, h - 20), rng.integers(0, w - 20)
            depth[v0 : v0 + rng.integers(10, 150), u0 : u0 + rng.integers(10, 200)] = rng.uniform(0.3, 4.0)
        pose = optical_pose(np.array([0.0, 0.0, 1.2]), rotation_rpy(0.05, 0.2, 0.0))
    depth += rng.normal(0.0, 1.0, depth.shape) * 0.002 * depth**2
    drop = rng.random(depth.shape)
    depth[drop < 0.05] = np.nan
    depth[(drop >= 0.05) & (drop < 0.07)] = 0.0
    for _ in range(12):
        v0, u0 = rng.integers(0, h - 40), rng.integers(0, w - 60)
        depth[v0 : v0 + rng.integers(5, 40), u0 : u0 + rng.integers(5, 60)] = np.nan
    return depth.astype(np.float32), pose


@pytest.mark.parametrize("stride", [1, 2])
@pytest.mark.parametrize("kind", ["face", "clutter"])
def test_kernel_equals_the_numpy_path_on_noisy_full_frames(kind, stride):
    if kernels.library() is None:
        pytest.skip("no working C compiler on this machine")
    depth, pose = noisy_frame(kind, np.random.default_rng(5))
    params = FilterParams(stride=stride)
    geo = _geometry(D455, params)
    row_pass, row_fail, *_ = _ground_rows(geo.a, geo.b, params.min_range, pose[2, :3], pose[2, 3], params)
    assert (~(row_pass | row_fail)).sum() > 10  # the ground mask is tested pixel by pixel on some rows
    fast = filter_frame(depth, D455, pose, params)
    slow = filter_frame(depth, D455, pose, params, compiled=False)
    assert len(fast) > 300
    # Voxel for voxel, bit for bit: the same keys, the same float64 sums added in the same order.
    np.testing.assert_array_equal(fast, slow)
    again = filter_frame(depth, D455, pose, params)  # the kernel's accumulators come back zeroed
    np.testing.assert_array_equal(again, fast)


def test_the_baseline_build_equals_the_default_one(monkeypatch):
    """On x86-64 the default library picks an AVX2 clone at load; the baseline code alone (as on a CPU
    without AVX2) gives the very same cloud."""
    build = kernels.library
    if build() is None or build((kernels.NO_CLONES,)) is None:
        pytest.skip("no working C compiler on this machine")
    depth, pose = noisy_frame("clutter", np.random.default_rng(6))
    default = filter_frame(depth, D455, pose)
    monkeypatch.setattr(kernels, "library", lambda: build((kernels.NO_CLONES,)))
    np.testing.assert_array_equal(filter_frame(depth, D455, pose), default)


def test_no_compiler_runs_the_numpy_path_with_one_warning(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("FLIE_BT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("FLIE_BT_CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(kernels.FALLBACK, "warned", False)
    kernels.library.cache_clear()
    try:
        with caplog.at_level(logging.WARNING, logger="flie_bt.perception.kernels"):
            clouds = [filter_frame(hand_depth(), SMALL, level_pose()) for _ in range(2)]
            kernels.library.cache_clear()
            clouds.append(filter_frame(hand_depth(), SMALL, level_pose()))
        assert kernels.library() is None
    finally:
        kernels.library.cache_clear()  # the next test builds with the real compiler again
    assert len([r for r in caplog.records if "no C compiler" in r.message]) == 1
    assert list(tmp_path.iterdir()) == []
    for c in clouds:
        np.testing.assert_array_equal(c, filter_frame(hand_depth(), SMALL, level_pose(), compiled=False))


def test_filter_frame_is_reentrant_across_cameras():
    # The per-camera workspace must not leak one camera's frame into another's result.
    a = filter_frame(hand_depth(), SMALL, level_pose())
    rng = np.random.default_rng(0)
    filter_frame(rng.integers(32, 96, size=(12, 16)) / 64.0, DYADIC, level_pose())
    b = filter_frame(hand_depth(), SMALL, level_pose())
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------------------------
# voxel_downsample


def test_voxel_downsample_hand_worked():
    points = np.array(
        [
            [0.01, 0.01, 0.01],
            [0.03, 0.04, 0.02],  # same 5 cm voxel as the first
            [0.06, 0.00, 0.00],  # voxel (1, 0, 0)
            [-0.01, 0.00, 0.00],  # voxel (-1, 0, 0): floor, not truncation
            [np.nan, 0.0, 0.0],  # dropped
        ]
    )
    out = voxel_downsample(points, 0.05)
    np.testing.assert_allclose(out, [[-0.01, 0.0, 0.0], [0.02, 0.025, 0.015], [0.06, 0.0, 0.0]])


def test_voxel_downsample_empty_and_bad_leaf():
    assert voxel_downsample(np.empty((0, 3)), 0.05).shape == (0, 3)
    with pytest.raises(ValueError):
        voxel_downsample(np.zeros((2, 3)), 0.0)
    with pytest.raises(ValueError):
        voxel_downsample(np.zeros((2, 3)), math.nan)


points_strategy = arrays(
    np.float64,
    st.tuples(st.integers(1, 60), st.just(3)),
    elements=st.floats(-3.0, 3.0, allow_nan=False, width=32),
)


@settings(max_examples=60, deadline=None)
@given(points=points_strategy, leaf=st.sampled_from([0.01, 0.05, 0.2, 1.0]))
def test_voxel_downsample_properties(points, leaf):
    out = voxel_downsample(points, leaf)
    keys = np.floor(points / leaf)
    unique_keys = np.unique(keys, axis=0)
    assert len(out) == len(unique_keys)
    # Each centroid is the mean of exactly the points sharing its voxel, in voxel-index order.
    for centroid, key in zip(out, unique_keys, strict=True):
        members = points[np.all(keys == key, axis=1)]
        np.testing.assert_allclose(centroid, members.mean(axis=0), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# nearest_point


def test_nearest_point_empty_is_none():
    assert nearest_point(np.empty((0, 3)), np.zeros(3)) is None
    assert nearest_point([], [0.0, 0.0, 0.0]) is None


def test_nearest_point_hand_worked():
    cloud = np.array([[2.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, -1.5, 1.0]])
    np.testing.assert_array_equal(nearest_point(cloud, np.array([0.0, 0.0, 1.0])), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(nearest_point(cloud, np.array([3.0, 0.0, 1.0])), [2.0, 0.0, 1.0])


def test_nearest_point_ignores_non_finite_rows():
    cloud = np.array([[np.nan, 0.0, 0.0], [5.0, 0.0, 0.0]])
    np.testing.assert_array_equal(nearest_point(cloud, np.zeros(3)), [5.0, 0.0, 0.0])
    assert nearest_point(np.array([[np.nan, 0.0, 0.0]]), np.zeros(3)) is None


def test_nearest_point_returns_a_copy():
    cloud = np.array([[1.0, 2.0, 3.0]])
    p = nearest_point(cloud, np.zeros(3))
    p[0] = 99.0
    assert cloud[0, 0] == 1.0


# Millimetre grid over +-10 m: realistic magnitudes (squared distances cannot underflow), and ties.
coords = st.integers(-10_000, 10_000).map(lambda i: i / 1000.0)


@settings(max_examples=150, deadline=None)
@given(
    cloud=arrays(np.float64, st.tuples(st.integers(1, 80), st.just(3)), elements=coords),
    position=arrays(np.float64, (3,), elements=coords),
)
def test_nearest_point_is_exact_against_brute_force(cloud, position):
    p = nearest_point(cloud, position)
    assert p is not None
    assert any(np.array_equal(p, row) for row in cloud)
    best = min(math.dist(row, position) for row in cloud)
    assert math.dist(p, position) <= best * (1 + 1e-12)


def test_filter_frame_zero_min_range_still_drops_zero_depth():
    depth = nan_image()
    depth[2, 4] = 0.0
    depth[2, 3] = 0.01  # optical (-0.00125, -0.00125, 0.01): kept with min_range 0
    cloud = filter_frame(depth, SMALL, level_pose(), FilterParams(min_range=0.0))
    np.testing.assert_allclose(cloud, [[0.01, 0.00125, 1.00125]], atol=1e-7)


def _plane(n: int = 8, leaf: float = 0.05) -> np.ndarray:
    """An n x n patch of a wall at x = 2, voxel centroids one leaf apart (what a surface leaves)."""
    y, z = np.meshgrid(np.arange(n) * leaf, 1.0 + np.arange(n) * leaf, indexing="ij")
    return np.column_stack((np.full(y.size, 2.0), y.ravel(), z.ravel()))


def test_cluster_points_keeps_a_surface_and_drops_isolated_outliers():
    wall = _plane()  # 64 points, one cluster
    outliers = np.array([[3.0, -1.0, 0.25], [3.05, -1.0, 0.25], [2.5, 1.5, 0.3], [-1.0, 2.0, 0.22]])
    cloud = np.vstack((outliers[:2], wall, outliers[2:]))
    kept = cluster_points(cloud, 0.1, 10)
    np.testing.assert_array_equal(kept, wall)  # order kept, the pair and the singles gone
    np.testing.assert_array_equal(cluster_points(cloud, 0.1, 2), np.vstack((outliers[:2], wall)))


def test_cluster_points_min_size_one_is_off_and_small_clouds_are_empty():
    cloud = np.array([[0.0, 0.0, 1.0], [5.0, 0.0, 1.0], [np.nan, 0.0, 1.0]])
    np.testing.assert_array_equal(cluster_points(cloud, 0.1, 1), cloud[:2])
    assert cluster_points(cloud, 0.1, 10).shape == (0, 3)
    assert cluster_points(np.zeros((0, 3)), 0.1, 10).shape == (0, 3)
    with pytest.raises(ValueError, match="radius"):
        cluster_points(_plane(), 0.0, 10)


def test_cluster_points_links_a_chain_within_the_radius():
    chain = np.column_stack((np.arange(12) * 0.09, np.zeros(12), np.ones(12)))  # 9 cm steps: one cluster
    assert len(cluster_points(chain, 0.1, 12)) == 12
    assert len(cluster_points(chain, 0.08, 2)) == 0  # no two points within 8 cm
