"""Per-frame perception cost at the D455's 848x480: the planning step and the ORB score, each against a
baseline timed in the same run.

Planning step (depth frame -> P_c -> nearest point of interest -> next view pose):

* ``fast``: ``filter_frame`` (crop on the depth image, voxel keys per pixel, centroids moved to the world
  after averaging), by default in its compiled kernel (``flie_bt/perception/kernels.c``), ``nearest_point``
  (exact argmin), ``next_view_pose`` (H3's planner).
* ``numpy`` baseline (figures ``..._vs_numpy``): the same step on ``filter_frame``'s numpy path
  (``compiled=False``, what runs without a C compiler); the script checks that both give the same P_c,
  bit for bit.
* ``literal`` baseline, the paper's pipeline written plainly in vectorised numpy/scipy: deproject every
  valid pixel, transform the whole cloud to the world, voxelise the whole cloud (world-aligned grid,
  ``voxel_downsample``), crop the voxels by the camera-frame bounds and the ground mask, build a scipy
  ``cKDTree`` of P_c and query it for the point nearest the MAV, then ``next_view_pose``.
  The two P_c differ only where the paper's order (voxelise, then crop) and ours (crop, then voxelise,
  as PCL's VoxelGrid does with filter limits) differ at the crop boundary, and in the grid's frame; the
  script prints how far apart their points of interest and next view poses are.

Frames are ray-cast from boxes (analytic z-depth, so no renderer is needed): ``face`` is a block face
at 1 m with a protrusion at 0.8 m, filling the view (the inspection case: ~all 407k pixels pass the
crop); ``clutter`` is 30 boxes at 0.3-4 m over a floor, camera pitched down, with D455-like z^2 noise,
5 % dropouts and NaN holes. Both carry z^2 noise (2 mm at 1 m), so voxel keys flicker across voxel faces
as on a real sensor.

ORB score (H2's ``SceneRecognizer.score``: ORB detect+compute on the candidate, then unique matches
against the stored query) on a rendered-like textured image pair (procedural texture, the candidate
a shifted and slightly rotated view of the query). The recogniser counts the matches in C from popcounts
(``flie_hamming_matches``). Baseline ``..._vs_numpy``: its numpy path, ``SceneRecognizer(compiled=False)``,
whose Hamming matrix is one float32 product with two descriptor bits packed per float (130 columns,
exact: ``SceneRecognizer._packed_product``). Baseline (``orb_score_848x480``): the recogniser before issue
15's packing, ``SceneRecognizer(packed=False, compiled=False)``, the same matches from the ±1 product
over all 256 bits (the script prints both γ: they are equal, as on every pair
``tests/test_scene.py`` draws). Second baseline (``..._vs_textbook``): the textbook implementation of
the same score, ``cv2.ORB.detectAndCompute`` + ``cv2.BFMatcher(NORM_HAMMING).knnMatch(k=2)`` with the
same ratio test, the same distance cap and a cross-check by a reverse ``BFMatcher.match`` (the query's
descriptors precomputed, as the recogniser stores them). Issue 15's target is 10 ms per frame.

Floors, timed in the same run: what the exact pipelines cannot go below with the primitives they are built
from. Planning, the numpy path's: the three weighted scatter-adds (``np.bincount``, float64 weights, inputs
prepared outside the timing) over every pixel's voxel index that any exact voxel-centroid filter of the frame
needs (the sums of x, y and z; the count rides with z), in the filter's scatter order (each row's columns
block-transposed, so consecutive adds hit different voxels: ~1.9 ms against ~2.7 ms in image order on a quiet
core). Three sums of 24-bit reals per voxel do not fit one float64; ``np.add.at`` and ``scipy.sparse``
products were no faster; a fused C loop doing the whole filter in one pass took ~4 ms in image order, ~3.3 ms
in scatter order; scattering only the kept pixels saves nothing on the face (99 % kept) and costs more than it
saves on the clutter frame (42 % kept: compaction + 3 scatter-adds 2.9 ms against 1.9 ms).
Above that floor the step spends ~2.5 ms making the scatter-adds' inputs. The script times each stage of
``filter_frame`` alone on its hot workspace (``stage, ...`` lines; figures for the face, shared core):
reorder the frame into scatter order (one strided copy, ~0.2 ms: the order that saves ~0.8 ms in the
scatter-adds), the bounds (~0.2 ms: ``cv2.inRange`` tests range, lateral bound and NaN/Inf/0 at once;
the ground mask touches only the rows the plane cuts), x and y in voxels (~0.25 ms: two float32
products, the keys' input and two of the three sums), the voxel index (~0.7 ms: three floors, two
``cv2`` combines, the trash bins, then float32 -> int32 -> intp, as ``np.bincount`` takes intp and
numpy's direct float32 -> int64 cast is slower than the two), the sums (~0.5 ms above the scatter-adds:
float64 weights, which ``np.bincount`` requires, the count riding on z). Each pass reads and writes
1.6-3.3 MB; inside the step they cost ~1.4x what they cost alone (the frame's ~24 MB of buffers do not
stay in cache). Tried for issue 15, exact but no faster, so not kept: the stages on 24- to 160-row
chunks (intermediates in L2), x and y written straight to float64 (two copies fewer, ~10 % slower in
all), the last combine straight to int32 (``cv2.addWeighted`` with an int32 output), scalar bounds for
``cv2.inRange`` (it is compute-bound: same 0.15 ms). 3 ms would need these ~18 passes in ~1 ms, i.e.
fewer passes than numpy can fuse (the fused C loop above: 3.3 ms).
The compiled kernel (issue 15) goes below that floor: per row, one vectorised pass makes every pixel's
bounds, ground test, x, y and bin (float32, as numpy: the same bins), then a scalar pass adds the row's
pixels in scatter order into each bin's three float64 sums (z + pack, x, y: numpy's sums in numpy's
order, so the cloud is the numpy path's bit for bit); a bitmap of touched bins gives the occupied ones in
bin order and zeroes them for the next frame. No frame-sized intermediate is written. Measured in a C
harness on the face frame (shared core, so minima): ~0.95 ms for the kernel, ~0.3 ms of it the key pass
with AVX2 (0.7 ms on SSE2: the library carries both, ``target_clones``, picked at load). Tried and not
kept: summing runs of equal key in registers (53 % of consecutive kept pixels of the face frame change
voxel in image order: the face sits on a voxel face and its keys flicker, so the branch mispredicts on
every other pixel); the scatter in image order (~15 % slower than scatter order in C too); one 32-byte
record (1, x, y, z as doubles) per pixel for a single vector add per pixel (2.5x slower: the 27 kB row of
records leaves L1).
ORB: ``cv2.ORB.detectAndCompute`` alone (the paper's ORB at 848x480, 8 levels: ~5 ms) for the recogniser;
the numpy path adds the packed 1000 x 1000 x 130 product as one float32 ``sgemm`` (BLAS near the core's
peak; OpenCV's ``batchDistance`` and numpy's ``bitwise_count`` were slower than the 256-column product,
which takes twice as long as the packed one; three bits a float do not fit float32's 24 bits). Above
that floor the numpy path spent ~1.5 ms: the grey conversion (~0.2 ms), the candidate's packed rows
(~0.15 ms), one elementwise pass (the distance's bits masked out of the product's float32 bit pattern,
~0.15 ms), the matcher's row argmax, column maximum and second-best row maximum (~0.7 ms: three passes
over the 4 MB matrix; the second best only on the rows still in was slower on a related pair, the copy
costing what the pass saves). Since issue 15 the compiled recogniser skips the product: per candidate
descriptor one loop over the query's takes four 64-bit popcounts of the XOR (x86-64-v3 clone: POPCNT)
and keeps every query descriptor's nearest distance on the way, then two vectorised passes over the
row's 1000 distances (in L1) find the leftmost nearest (the smallest d << 15 | j) and the second
nearest; ~1.8 ms for the 1000 x 988 pairs in a C harness (shared core), ~2.6 against ~4.0 ms for the
numpy path's rows, product and matcher in the script (the ``matches alone`` line); the same count
(tests/test_scene.py against a plain reference, ties and all-ones rows included). A first step kept
the product and moved only the mask and the matcher into C (~0.2 against ~0.65 ms); the popcounts
replaced it. Tried and not kept: 4 candidate rows a pass over the query (no faster: the popcounts are
the bound; an AVX2 nibble-table popcount with intrinsics might reach ~1.1 ms), the candidate's packed
rows in C (0.16 against np.unpackbits' 0.15 ms), the grey conversion into a reused buffer (no faster).
The numpy path's popcounts come from the unpacked bits' words (0.04 against 0.12 ms for the table
lookup). ORB on 4 pyramid
levels instead of 8 detects ~17 % faster and left the single-structure mission's revisits unchanged,
but moves every γ (a shifted view in ``tests/test_scene.py`` falls to 0.347 against its bound 0.35):
not taken, the paper's ORB is kept.
The figures print ``floor_ms`` next to ``median_ms``.

Everything runs on one core: OMP/OpenBLAS/MKL threads are set to 1 before numpy is imported and OpenCV's
to 1. Fast and baseline are interleaved (a batch of fast calls, then one baseline call) so that load
from other processes on a shared machine hits both alike; medians are taken after warm-up.

Usage: python benchmarks/perception.py [--repeats 200] [--baseline-repeats 30]
The last lines are one JSON object per figure:
{"name": ..., "median_ms": ..., "baseline_median_ms": ..., "ratio": baseline / median[, "floor_ms": ...]}.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from flie_bt.perception import kernels  # noqa: E402
from flie_bt.perception.camera import CameraIntrinsics, optical_pose, rotation_rpy  # noqa: E402
from flie_bt.perception.cloud import (  # noqa: E402
    FilterParams,
    _apply_ground_mask,
    _centroids,
    _geometry,
    _scatter_block,
    _to_scatter_order,
    _voxel_bins,
    depth_to_points,
    filter_frame,
    nearest_point,
    voxel_downsample,
)
from flie_bt.perception.scene import SceneRecognizer, _candidate_rows, _Features, _query_rows  # noqa: E402
from flie_bt.planning.inspection import InspectionParams, ViewPose, next_view_pose  # noqa: E402

cv2.setNumThreads(1)

CAMERA = CameraIntrinsics.from_fov(848, 480, 86.0, 57.0)


# --------------------------------------------------------------------------------------- scenes


@dataclass(frozen=True)
class Frame:
    name: str
    depth: np.ndarray  # (480, 848) float32 z-depth, metres; 0 = no return, NaN = hole
    transform: np.ndarray  # T_world_optical
    position: np.ndarray  # MAV position (the camera centre here)


def ray_cast(transform: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]], floor: bool) -> np.ndarray:
    """z-depth of the nearest box face (or the floor z = 0) along every pixel ray; inf for no hit."""
    u = np.arange(CAMERA.width)
    v = np.arange(CAMERA.height)
    a = (u - CAMERA.cx) / CAMERA.fx
    b = (v - CAMERA.cy) / CAMERA.fy
    rays = np.stack(np.broadcast_arrays(a[None, :], b[:, None], 1.0), axis=-1)  # optical, z = 1
    d = rays @ transform[:3, :3].T  # world direction per unit of z-depth
    o = transform[:3, 3]
    depth = np.full((CAMERA.height, CAMERA.width), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        for lo, hi in boxes:
            t1 = (lo - o) * inv
            t2 = (hi - o) * inv
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (far >= near) & (near > 0.0)
            depth = np.where(hit & (near < depth), near, depth)
        if floor:
            t = -o[2] * inv[..., 2]
            depth = np.where((t > 0.0) & (t < depth), t, depth)
    return depth


def d455_noise(depth: np.ndarray, rng: np.random.Generator, dropout: float) -> np.ndarray:
    """z^2 noise (2 mm at 1 m), random dropouts (NaN), no return (0) below 0.4 m and beyond 6 m."""
    noisy = depth + rng.normal(0.0, 1.0, depth.shape) * 0.002 * np.minimum(depth, 10.0) ** 2
    noisy[rng.random(depth.shape) < dropout] = np.nan
    noisy[(depth < 0.4) | (depth > 6.0)] = 0.0
    return noisy.astype(np.float32)


def box(
    center: tuple[float, float, float], size: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.asarray(center, float), np.asarray(size, float) / 2.0
    return c - s, c + s


def face_frame(rng: np.random.Generator) -> Frame:
    position = np.array([0.0, 0.0, 1.0])
    transform = optical_pose(position, rotation_rpy(0.0, 0.0, 0.0))
    boxes = [
        box((1.3, 0.0, 1.25), (0.6, 4.0, 2.5)),  # block face at x = 1.0
        box((0.9, -0.05, 1.05), (0.2, 0.5, 0.5)),  # protrusion, its face at x = 0.8
    ]
    depth = ray_cast(transform, boxes, floor=True)
    return Frame("face", d455_noise(depth, rng, dropout=0.01), transform, position)


def clutter_frame(rng: np.random.Generator) -> Frame:
    position = np.array([0.0, 0.0, 1.2])
    transform = optical_pose(position, rotation_rpy(0.05, 0.2, 0.0))  # rolled, pitched down
    boxes = []
    for _ in range(30):
        rng_x = rng.uniform(0.3, 4.0)
        half_width = rng_x * math.tan(math.radians(43.0))
        center = (rng_x, rng.uniform(-half_width, half_width), rng.uniform(0.0, 2.0))
        boxes.append(box(center, tuple(rng.uniform(0.1, 0.7, 3))))
    depth = ray_cast(transform, boxes, floor=True)
    noisy = d455_noise(depth, rng, dropout=0.05)
    for _ in range(12):  # specular holes
        v0, u0 = rng.integers(0, CAMERA.height - 40), rng.integers(0, CAMERA.width - 60)
        noisy[v0 : v0 + rng.integers(5, 40), u0 : u0 + rng.integers(5, 60)] = np.nan
    return Frame("clutter", noisy, transform, position)


# --------------------------------------------------------------------------------------- pipelines


def fast_step(
    frame: Frame, params: FilterParams, planner: InspectionParams, compiled: bool = True
) -> tuple[ViewPose, np.ndarray]:
    cloud = filter_frame(frame.depth, CAMERA, frame.transform, params, compiled=compiled)
    poi = nearest_point(cloud, frame.position)
    if poi is None:
        raise RuntimeError(f"{frame.name}: empty P_c")
    return next_view_pose(frame.position, poi, planner), poi


def literal_step(
    frame: Frame, params: FilterParams, planner: InspectionParams
) -> tuple[ViewPose, np.ndarray]:
    rotation, translation = frame.transform[:3, :3], frame.transform[:3, 3]
    optical = depth_to_points(frame.depth, CAMERA)  # every valid pixel
    world = optical @ rotation.T + translation  # the whole cloud in the world
    voxels = voxel_downsample(world, params.voxel_size)  # the whole cloud voxelised
    in_camera = (voxels - translation) @ rotation  # crop by the camera-frame bounds
    keep = (
        (in_camera[:, 2] >= params.min_range)
        & (in_camera[:, 2] <= params.max_range)
        & (np.abs(in_camera[:, 0]) <= params.lateral_limit)
        & (voxels[:, 2] > params.ground_mask)
    )
    cloud = voxels[keep]
    _, index = cKDTree(cloud).query(frame.position)
    poi = cloud[index]
    return next_view_pose(frame.position, poi, planner), poi


def scatter_floor(frame: Frame, params: FilterParams) -> Callable[[], object]:
    """The three scatter-adds of an exact voxel-centroid filter of ``frame``, inputs prepared here."""
    z = frame.depth.astype(np.float64)
    a = (np.arange(CAMERA.width) - CAMERA.cx) / CAMERA.fx
    b = (np.arange(CAMERA.height) - CAMERA.cy) / CAMERA.fy
    xyz = np.stack((a[None, :] * z, b[:, None] * z, z), axis=-1).reshape(-1, 3)
    world_z = xyz @ frame.transform[2, :3] + frame.transform[2, 3]
    with np.errstate(invalid="ignore"):
        valid = (  # the filter's bounds: rejected pixels go to spread-out trash bins, as in filter_frame
            (xyz[:, 2] >= params.min_range)
            & (xyz[:, 2] <= params.max_range)
            & (np.abs(xyz[:, 0]) <= params.lateral_limit)
            & (world_z > params.ground_mask)
        )
    keys = np.floor(np.where(valid[:, None], xyz, 0.0) / params.voxel_size).astype(np.intp)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    bins = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    trash = np.arange(len(bins)) % 4096 + int(span.prod())
    bins = np.where(valid, bins, trash)
    n = int(bins.max()) + 1
    weights = [np.where(valid, xyz[:, i], 0.0) for i in range(3)]
    # In the filter's scatter order: each row's columns visited block-transposed (see _scatter_block).
    block = _scatter_block(CAMERA.width)
    h, w = CAMERA.height, CAMERA.width

    def scatter_order(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a.reshape(h, block, w // block).transpose(0, 2, 1)).reshape(-1)

    bins = scatter_order(bins)
    weights = [scatter_order(wt) for wt in weights]
    return lambda: [np.bincount(bins, weights=wt, minlength=n) for wt in weights]


def filter_stages(frame: Frame, params: FilterParams) -> list[tuple[str, Callable[[], object]]]:
    """``filter_frame``'s stages, each re-run alone on the workspace that one call on ``frame`` filled
    (inputs hot in cache, so each is a lower bound of its cost inside the step)."""
    filter_frame(frame.depth, CAMERA, frame.transform, params, compiled=False)
    geo = _geometry(CAMERA, params)
    buf = geo.workspace.cached(False)
    rotation, translation = frame.transform[:3, :3], frame.transform[:3, 3]
    z, mask, xs, ys = buf["z"], buf["mask"], buf["xs"], buf["ys"]

    def bounds() -> None:
        cv2.inRange(z, geo.lo, geo.hi, dst=mask)
        _apply_ground_mask(mask, z, geo, rotation[2], float(translation[2]), params)

    def optical_xy() -> None:
        np.multiply(z, geo.ax, out=xs)
        np.multiply(z, geo.by, out=ys)

    return [
        ("reorder the frame (1 strided copy)", lambda: _to_scatter_order(frame.depth, geo.block, z)),
        ("bounds (inRange, ground rows)", bounds),
        ("x, y in voxels (2 products)", optical_xy),
        (
            "voxel index (8 passes: floor x3, combine x2, trash, to int32, to intp)",
            lambda: _voxel_bins(z, xs, ys, mask, geo, buf),
        ),
        (
            "sums and centroids (4 weight passes, 3 bincounts, the kept bins)",
            lambda: _centroids(z, xs, ys, buf["bins"], geo, rotation, translation, params, buf["w64"]),
        ),
    ]


# --------------------------------------------------------------------------------------- ORB pair


def texture(rng: np.random.Generator, height: int = 1000, width: int = 1600) -> np.ndarray:
    """A rendered-like RGB texture: multi-octave noise, block outlines, blobs, a lighting gradient."""
    gray = np.zeros((height, width), np.float32)
    for octave, weight in ((8, 0.5), (32, 0.3), (128, 0.2)):
        small = rng.random((max(2, height * octave // width), octave)).astype(np.float32)
        gray += weight * cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    img = (np.clip(gray, 0.0, 1.0) * 160 + 40).astype(np.uint8)
    img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    for _ in range(120):  # EverBlock-like blocks with printed patterns
        x, y = int(rng.integers(0, width - 80)), int(rng.integers(0, height - 60))
        w, h = int(rng.integers(30, 160)), int(rng.integers(20, 120))
        colour = tuple(int(c) for c in rng.integers(0, 255, 3))
        cv2.rectangle(img, (x, y), (x + w, y + h), colour, int(rng.integers(1, 4)))
    for _ in range(300):
        centre = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        colour = tuple(int(c) for c in rng.integers(0, 255, 3))
        cv2.circle(img, centre, int(rng.integers(2, 14)), colour, -1)
    ramp = np.linspace(0.75, 1.1, width, dtype=np.float32)[None, :, None]
    return np.clip(img * ramp, 0, 255).astype(np.uint8)


def view(tex: np.ndarray, shift_x: float, angle_deg: float, scale: float) -> np.ndarray:
    """An 848x480 view of the texture: a similarity warp about the texture's centre."""
    h, w = tex.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2.0, h / 2.0), angle_deg, scale)
    m[0, 2] += -(w - CAMERA.width) / 2.0 - shift_x
    m[1, 2] += -(h - CAMERA.height) / 2.0
    return cv2.warpAffine(tex, m, (CAMERA.width, CAMERA.height), flags=cv2.INTER_LINEAR)


class TextbookScore:
    """γ = unique matches / candidate descriptors with OpenCV's ORB and brute-force matcher."""

    def __init__(self, query_rgb: np.ndarray, n_features: int, ratio: float, max_distance: int) -> None:
        self.orb = cv2.ORB_create(nfeatures=n_features)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self.ratio, self.max_distance = ratio, max_distance
        _, self.query = self.orb.detectAndCompute(cv2.cvtColor(query_rgb, cv2.COLOR_RGB2GRAY), None)

    def score(self, image_rgb: np.ndarray) -> float:
        _, desc = self.orb.detectAndCompute(cv2.cvtColor(image_rgb, cv2.COLOR_RGB2GRAY), None)
        if desc is None or len(desc) == 0:
            return 0.0
        forward = self.matcher.knnMatch(desc, self.query, k=2)
        backward = {m.queryIdx: m.trainIdx for m in self.matcher.match(self.query, desc)}
        matched = set()
        for pair in forward:
            if not pair:
                continue
            best = pair[0]
            if best.distance > self.max_distance or backward.get(best.trainIdx) != best.queryIdx:
                continue
            if len(pair) > 1 and not best.distance < self.ratio * pair[1].distance:
                continue
            matched.add(best.trainIdx)
        return len(matched) / len(desc)


# --------------------------------------------------------------------------------------- timing


@dataclass
class Timing:
    """Medians in ms of wall time (the figure) and of this thread's CPU time (time lost to other
    processes on a loaded machine shows as wall >> CPU)."""

    wall_ms: float
    cpu_ms: float
    base_wall_ms: float
    base_cpu_ms: float

    def text(self) -> str:
        return (
            f"{self.wall_ms:.3f} ms (CPU {self.cpu_ms:.3f}), baseline {self.base_wall_ms:.3f} ms "
            f"(CPU {self.base_cpu_ms:.3f})"
        )


def interleaved(
    fast: Callable[[], object], baseline: Callable[[], object], repeats: int, baseline_repeats: int
) -> Timing:
    """Medians after warm-up, the fast calls batched between single baseline calls."""
    for _ in range(5):
        fast()
    baseline()
    fast_times: list[tuple[float, float]] = []
    base_times: list[tuple[float, float]] = []

    def timed(fn: Callable[[], object], into: list[tuple[float, float]]) -> None:
        c0, t0 = time.thread_time(), time.perf_counter()
        fn()
        into.append((time.perf_counter() - t0, time.thread_time() - c0))

    per_batch = max(1, math.ceil(repeats / baseline_repeats))
    while len(fast_times) < repeats or len(base_times) < baseline_repeats:
        if len(base_times) < baseline_repeats:
            timed(baseline, base_times)
        for _ in range(per_batch):
            if len(fast_times) >= repeats:
                break
            timed(fast, fast_times)
    f, b = np.array(fast_times) * 1e3, np.array(base_times) * 1e3
    return Timing(*np.median(f, axis=0), *np.median(b, axis=0))


def figure(name: str, timing: Timing, floor_ms: float | None = None) -> dict[str, object]:
    result: dict[str, object] = {
        "name": name,
        "median_ms": round(timing.wall_ms, 3),
        "baseline_median_ms": round(timing.base_wall_ms, 3),
        "ratio": round(timing.base_wall_ms / timing.wall_ms, 2),
    }
    if floor_ms is not None:
        result["floor_ms"] = round(floor_ms, 3)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=200, help="timed calls of each fast variant")
    parser.add_argument("--baseline-repeats", type=int, default=30, help="timed calls of each baseline")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    params, planner = FilterParams(), InspectionParams()
    figures = []

    frames = [face_frame(rng), clutter_frame(rng)]
    for frame in frames:
        valid = np.isfinite(frame.depth) & (frame.depth > 0)
        cloud = filter_frame(frame.depth, CAMERA, frame.transform, params)
        pose_f, poi_f = fast_step(frame, params, planner)
        _, poi_n = fast_step(frame, params, planner, compiled=False)
        numpy_cloud = filter_frame(frame.depth, CAMERA, frame.transform, params, compiled=False)
        assert np.array_equal(numpy_cloud, cloud), "the kernel and the numpy path differ"
        pose_l, poi_l = literal_step(frame, params, planner)
        print(
            f"{frame.name}: {valid.sum()} valid pixels, P_c {len(cloud)} voxels; "
            f"POI fast {np.round(poi_f, 3)} literal {np.round(poi_l, 3)} "
            f"(|diff| {np.linalg.norm(poi_f - poi_l) * 1e3:.1f} mm); next pose |diff| "
            f"{np.linalg.norm(pose_f.position - pose_l.position) * 1e3:.1f} mm, "
            f"yaw diff {math.degrees(abs(pose_f.yaw - pose_l.yaw)):.2f} deg; kernel and numpy path: the "
            f"same P_c and POI, bit for bit ({np.array_equal(poi_f, poi_n)})"
        )
        kernel = interleaved(
            lambda f=frame: fast_step(f, params, planner),
            lambda f=frame: fast_step(f, params, planner, compiled=False),
            args.repeats,
            args.repeats // 2,
        )
        figures.append(figure(f"planning_step_{frame.name}_848x480_vs_numpy", kernel))
        print(f"  planning step: fast {kernel.text()} (the numpy path)")
        timing = interleaved(
            lambda f=frame: fast_step(f, params, planner),
            lambda f=frame: literal_step(f, params, planner),
            args.repeats,
            args.baseline_repeats,
        )
        floor = interleaved(
            scatter_floor(frame, params),
            lambda f=frame: fast_step(f, params, planner),
            args.repeats // 2,
            args.repeats // 4,
        )
        figures.append(figure(f"planning_step_{frame.name}_848x480", timing, floor.wall_ms))
        print(f"  planning step: fast {timing.text()} (literal)")
        print(
            f"  numpy path's floor, 3 scatter-adds over {frame.depth.size} pixels: {floor.text()} "
            f"(the fast step)"
        )
        stage_ms = []
        for label, stage in filter_stages(frame, params):  # the numpy path's
            stage_ms.append(interleaved(stage, lambda f=frame: fast_step(f, params, planner), 60, 10).wall_ms)
            print(f"    numpy stage, {label}: {stage_ms[-1]:.3f} ms")
        print(
            f"    numpy stages alone sum to {sum(stage_ms):.3f} ms of its step's {kernel.base_wall_ms:.3f} ms"
        )

    # The same step subsampling every other pixel (stride 2): an operating option, not the default.
    frame = frames[0]
    strided = FilterParams(stride=2)
    timing = interleaved(
        lambda: fast_step(frame, strided, planner),
        lambda: literal_step(frame, params, planner),
        args.repeats,
        max(5, args.baseline_repeats // 3),
    )
    figures.append(figure("planning_step_face_848x480_stride2", timing))
    print(f"  face, stride 2: fast {timing.text()} (literal at stride 1)")

    tex = texture(np.random.default_rng(args.seed + 1))
    query = view(tex, 0.0, 0.0, 1.0)
    candidate = view(tex, 0.2 * CAMERA.width, 3.0, 1.03)  # the next view: 80 % overlap, turned a bit
    recognizer = SceneRecognizer()
    previous = SceneRecognizer(packed=False, compiled=False)  # numpy, the ±1 product over all 256 bits
    numpy_path = SceneRecognizer(compiled=False)  # numpy, the packed product
    for r in (recognizer, previous, numpy_path):
        r.set_query(query)
    textbook = TextbookScore(query, recognizer.n_features, recognizer.ratio or 1.0, recognizer.max_distance)
    similarity, n_matches, n_desc = recognizer.score(candidate)
    print(
        f"ORB: recogniser γ = {similarity:.3f} ({n_matches}/{n_desc}), previous (±1 product) γ = "
        f"{previous.score(candidate)[0]:.3f}, numpy path γ = {numpy_path.score(candidate)[0]:.3f}, "
        f"textbook γ = {textbook.score(candidate):.3f}, "
        f"self γ = {recognizer.score(query)[0]:.3f}"
    )
    score = lambda: recognizer.score(candidate)  # noqa: E731
    orb_repeats, orb_baseline_repeats = max(30, args.repeats // 4), max(10, args.baseline_repeats)
    timing = interleaved(score, lambda: previous.score(candidate), orb_repeats, orb_baseline_repeats)
    vs_textbook = interleaved(score, lambda: textbook.score(candidate), orb_repeats, orb_baseline_repeats)
    vs_numpy = interleaved(score, lambda: numpy_path.score(candidate), orb_repeats, orb_repeats // 2)
    orb = cv2.ORB_create(nfeatures=recognizer.n_features)
    gray = cv2.cvtColor(candidate, cv2.COLOR_RGB2GRAY)
    _, desc_c = orb.detectAndCompute(gray, None)
    _, desc_q = orb.detectAndCompute(cv2.cvtColor(query, cv2.COLOR_RGB2GRAY), None)
    rows_c, rows_q = _candidate_rows(desc_c), _query_rows(desc_q)
    detect = interleaved(lambda: orb.detectAndCompute(gray, None), score, 40, 10)
    gemm = interleaved(lambda: rows_c @ rows_q.T, score, 40, 10)
    gflops = 2.0 * len(rows_c) * len(rows_q) * rows_c.shape[1] / gemm.cpu_ms * 1e-6
    lib = kernels.library()
    if lib is not None:  # the compiled matcher against the numpy path's, on the same descriptors
        features_c = _Features(desc_c)
        matcher = interleaved(
            lambda: recognizer._kernel_matches(lib, desc_c, recognizer._query.descriptors),
            lambda: numpy_path._count_matches(features_c, numpy_path._query),
            60,
            30,
        )
    figures.append(figure("orb_score_848x480", timing, detect.wall_ms))
    figures.append(figure("orb_score_848x480_vs_textbook", vs_textbook))
    figures.append(figure("orb_score_848x480_vs_numpy", vs_numpy, detect.wall_ms + gemm.wall_ms))
    print(f"  ORB score: recogniser {timing.text()} (previous: the ±1 product)")
    print(f"  ORB score: recogniser {vs_numpy.text()} (the numpy path)")
    if lib is not None:
        print(
            f"    the matches alone: C (popcounts, one pass) {matcher.wall_ms:.3f} ms, numpy (packed rows, "
            f"sgemm, mask, row best, column max, second best) {matcher.base_wall_ms:.3f} ms"
        )
    print(f"  ORB score: recogniser {vs_textbook.text()} (textbook OpenCV)")
    print(f"  floor, ORB detect+describe: {detect.text()} (the score)")
    print(
        f"  the numpy path's floor adds the {len(rows_c)}x{len(rows_q)}x{rows_c.shape[1]} packed Hamming "
        f"product as sgemm ({gflops:.0f} GFLOP/s of CPU time): {gemm.text()} (the score)"
    )

    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    print(f"load average during the run: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs")
    for fig in figures:
        print(json.dumps(fig))


if __name__ == "__main__":
    main()
