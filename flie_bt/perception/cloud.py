"""Depth image -> filtered world-frame cloud P_c -> nearest point of interest.

The paper (section 2, table 1) feeds every D455 frame through a "VoxelGridFilter": drop NaN/Inf, keep
0.5-1.5 m along the view direction and -1..1 m laterally in the camera frame, mask the ground below
0.2 m, voxel-downsample, then take the point nearest the MAV (they build a k-d tree for it).

Done literally (deproject all 407k pixels of an 848x480 frame, transform them, voxelise, crop, build a
k-d tree) that costs tens of milliseconds a frame. :func:`filter_frame` computes the same cloud in a
few milliseconds because it never materialises the points it will throw away:

* Both camera-frame bounds are per-pixel tests on the depth ``z`` alone: the range bound is
  ``min_range <= z <= max_range`` and, since optical ``x = (u - cx) z / fx``, the lateral bound is
  ``z <= lateral_limit / |(u - cx) / fx|``, a per-column ceiling. One ``cv2.inRange`` does both and
  also rejects NaN, +-Inf and zero depth.
* The ground mask ``world z > ground_mask`` is linear in ``z`` along each pixel ray; whole image rows
  are accepted or rejected from the camera pose, and only the rows where the ground plane cuts the
  range window are tested pixel by pixel (none at all for a level camera 1 m up).
* Voxels are keyed in the optical frame (the frame the sensor publishes, where the paper's PCL filter
  ran): ``(floor(x/leaf), floor(y/leaf), floor(z/leaf))`` with ``x = z (u - cx) / fx`` etc., computed
  per pixel on the depth image itself (one combined bin number, no point array is built); rejected
  pixels go to trash bins that no voxel uses. Three scatter-adds (``np.bincount``) give each voxel's
  count (packed with its sum of z), sum of x and sum of y. Centroids are linear, so they are moved to
  the world frame *after* averaging: a few thousand points instead of 407k. (Grouping runs of equal
  key along rows is faster on clean data but falls apart on real depth noise: a face at the 1 m
  standoff sits on a voxel face and its keys flicker pixel by pixel.)
* The pixels are scatter-added in a permuted order, each row's columns block-transposed so that
  consecutive adds are ~50 columns apart: in image order a voxel's pixels in a row are added one after
  another into the same bin and each add waits for the previous one; permuted, the three scatter-adds
  of an 848x480 frame take ~30 % less (1.9 against 2.7 ms on a quiet core). The depth image is copied
  once into that order (every per-pixel table is built in it); the result does not depend on it but for
  float64 summation order.
* Per-camera tables and per-frame buffers are cached (fresh 1.6 MB arrays cost more in page faults
  than the arithmetic). In numpy about 5 ms per 848x480 frame on one core at stride 1 (6.2 ms in image
  order), 1.2 ms at stride 2; each of its ~20 passes over the frame costs ~0.1-0.2 ms.
* So by default the whole filter runs as one C loop (``kernels.c``, compiled at first use by
  :mod:`flie_bt.native`; ``compiled=False`` or no C compiler runs the numpy path): per row, a
  vectorised pass makes each pixel's bounds, ground test and bin in the same float32 arithmetic, then
  the row's pixels are added, in the scatter order above, into each voxel's three float64 sums (no
  per-pixel frame is written; rejected pixels go to 16 trash slots); the occupied voxels come out of a bitmap
  in bin order. The same cloud as the numpy path's, bit for bit (the same sums in the same order).
  About 1-1.5 ms a frame (``python benchmarks/perception.py`` times both in one run).

The arithmetic is float32 (the sensor's own precision); a point within ~1e-7 relative of a voxel face
or a bound may land on either side of it. The result equals
``voxel_downsample(crop(depth_to_points(...)), leaf)`` mapped to the world frame, row for row.
"""

from __future__ import annotations

import ctypes
import functools
import math
import threading
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from flie_bt.perception import kernels
from flie_bt.perception.camera import CameraIntrinsics

__all__ = [
    "FilterParams",
    "cluster_points",
    "depth_to_points",
    "filter_frame",
    "nearest_point",
    "voxel_downsample",
]

# Dense voxel-index tables up to this many bins; beyond it (very long ranges or tiny leaves) the
# occupied voxels are found by sorting instead.
_MAX_DENSE_BINS = 1 << 22
# The compiled kernel keeps 24 bytes of sums a bin (24 MB here); beyond this many bins numpy runs.
_MAX_KERNEL_BINS = 1 << 20


@dataclass(frozen=True)
class FilterParams:
    """Bounds of the paper's filter (table 1 values as defaults).

    Attributes:
        min_range: nearest kept optical depth z, metres (the D455 is noisy closer than 0.5 m).
        max_range: farthest kept optical depth z, metres (the paper's small room forced 1.5 m;
            exploration may use a longer range).
        lateral_limit: kept optical x in [-lateral_limit, lateral_limit], metres.
        ground_mask: kept world z strictly above this height, metres (removes the floor).
        voxel_size: voxel edge, metres; one point (the centroid) per occupied voxel.
        stride: pixel subsampling, 1 = every pixel, 2 = every other row and column, ...
    """

    min_range: float = 0.5
    max_range: float = 1.5
    lateral_limit: float = 1.0
    ground_mask: float = 0.2
    voxel_size: float = 0.05
    stride: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_range) and self.min_range >= 0.0):
            raise ValueError(f"min_range must be finite and >= 0, got {self.min_range}")
        if not (math.isfinite(self.max_range) and self.max_range > self.min_range):
            raise ValueError(f"max_range must be finite and > min_range, got {self.max_range}")
        if not (self.lateral_limit > 0.0):
            raise ValueError(f"lateral_limit must be > 0, got {self.lateral_limit}")
        if not math.isfinite(self.ground_mask):
            raise ValueError(f"ground_mask must be finite, got {self.ground_mask}")
        if not (math.isfinite(self.voxel_size) and self.voxel_size > 0.0):
            raise ValueError(f"voxel_size must be finite and > 0, got {self.voxel_size}")
        if int(self.stride) != self.stride or self.stride < 1:
            raise ValueError(f"stride must be an integer >= 1, got {self.stride}")
        object.__setattr__(self, "stride", int(self.stride))  # 2.0 from YAML slices like 2


def _check_depth(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    depth = np.asarray(depth)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"depth has shape {depth.shape}, intrinsics expect {(intrinsics.height, intrinsics.width)}"
        )
    return depth


def _check_stride(stride: int) -> int:
    if int(stride) != stride or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride}")
    return int(stride)


def depth_to_points(depth: np.ndarray, intrinsics: CameraIntrinsics, stride: int = 1) -> np.ndarray:
    """Optical-frame points ``(x, y, z)`` of the valid pixels, row-major, float64 ``(N, 3)``.

    ``depth`` is z-depth in metres, shape ``(height, width)``. Pixel ``(u, v)`` (column, row) with depth
    ``z`` deprojects to ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy``. NaN, +-Inf, zero and negative
    depths (the sensor's "no return") are dropped. ``stride`` keeps every stride-th row and column.
    """
    depth = _check_depth(depth, intrinsics)
    s = _check_stride(stride)
    z = depth[::s, ::s].astype(np.float64)
    rows, cols = np.nonzero(np.isfinite(z) & (z > 0.0))
    zv = z[rows, cols]
    u = cols * s
    v = rows * s
    x = (u - intrinsics.cx) / intrinsics.fx * zv
    y = (v - intrinsics.cy) / intrinsics.fy * zv
    return np.column_stack((x, y, zv))


def voxel_downsample(points: np.ndarray, leaf: float) -> np.ndarray:
    """One point per occupied voxel of edge ``leaf`` (metres): the centroid of the points in it.

    The grid is aligned with the frame of ``points`` and has a corner at its origin: point ``p`` lies in
    voxel ``floor(p / leaf)``. Non-finite rows are dropped. Output rows are ordered by voxel index
    (lexicographic in x, y, z), float64 ``(K, 3)``.
    """
    if not (math.isfinite(leaf) and leaf > 0.0):
        raise ValueError(f"leaf must be finite and > 0, got {leaf}")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        return np.empty((0, 3))
    keys = np.floor(pts / leaf).astype(np.int64)
    kmin = keys.min(axis=0)
    span = keys.max(axis=0) - kmin + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        rel = keys - kmin
        lin = (rel[:, 0] * span[1] + rel[:, 1]) * span[2] + rel[:, 2]
        _, inverse, counts = np.unique(lin, return_inverse=True, return_counts=True)
    else:  # astronomically sparse grid: sort the key rows themselves
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    n = len(counts)
    sums = np.column_stack([np.bincount(inverse, weights=pts[:, i], minlength=n) for i in range(3)])
    return sums / counts[:, None]


def nearest_point(cloud: np.ndarray, position: np.ndarray) -> np.ndarray | None:
    """The point of ``cloud`` nearest ``position`` (exact, Euclidean), or None for an empty cloud.

    A brute-force squared-distance argmin: P_c holds a few thousand voxels, where this beats building
    a k-d tree per frame by orders of magnitude and is exact. Ties go to the first row; non-finite
    rows are ignored (None if no finite row is left).
    """
    pts = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return None
    diff = pts - np.asarray(position, dtype=np.float64).reshape(3)
    d2 = np.einsum("ij,ij->i", diff, diff)
    i = int(np.argmin(d2))
    if not math.isfinite(d2[i]):
        d2 = np.where(np.isfinite(d2), d2, np.inf)
        i = int(np.argmin(d2))
        if not math.isfinite(d2[i]):
            return None
    return pts[i].copy()


def cluster_points(cloud: np.ndarray, radius: float, min_size: int) -> np.ndarray:
    """The points of ``cloud`` that belong to a cluster of at least ``min_size`` points.

    Clusters are the connected components of the graph that links two points closer than ``radius``
    (Euclidean clustering, PCL's ``EuclideanClusterExtraction`` with a minimum cluster size). A surface
    seen in a voxel-filtered frame is one dense component (neighbouring voxel centroids are about one
    leaf apart); depth-noise outliers — ground pixels whose noise lifts them above the ground mask, far
    from the camera where σ grows with Z² — are scattered points in components of one to a few.
    Rows keep their order; ``min_size`` <= 1 returns the cloud unchanged (finite rows only).
    """
    pts = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if int(min_size) <= 1 or len(pts) == 0:
        return pts
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    if len(pts) < min_size:
        return np.empty((0, 3))
    pairs = cKDTree(pts).query_pairs(float(radius), output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    return pts[sizes[labels] >= int(min_size)]


class _Workspace:
    """Reusable per-frame buffers. Fresh 1.6 MB arrays every frame cost more in page faults than the
    arithmetic; a lock keeps concurrent callers correct (the loser allocates its own)."""

    def __init__(self, h: int, w: int, key_dtype: type, n_bins: int) -> None:
        self.lock = threading.Lock()
        self.shape = (h, w)
        self.key_dtype = key_dtype
        self.n_bins = n_bins
        self._cached: dict[bool, dict[str, np.ndarray]] = {}

    def buffers(self, compiled: bool) -> dict[str, np.ndarray]:
        """Fresh buffers for the numpy path, or for the kernel (its accumulators zero, as it needs)."""
        h, w = self.shape
        if compiled:
            nb = self.n_bins
            return {
                "z": np.empty((h, w), np.float32),  # a contiguous float32 copy, when the frame is not
                "acc": np.zeros((nb + 16, 3)),  # sum z + pack, sum x, sum y per bin; 16 trash bins
                "occupied": np.zeros((nb + 16 + 63) // 64, np.uint64),
                "key": np.empty(w, np.int32),
                "xs": np.empty(w, np.float32),
                "ys": np.empty(w, np.float32),
                "zs": np.empty(w, np.float32),
                "out": np.empty((min(nb, h * w), 3)),
            }
        kdt = self.key_dtype
        return {
            "z": np.empty((h, w), np.float32),
            "mask": np.empty((h, w), np.uint8),
            "rejected": np.empty((h, w), np.uint8),
            "xs": np.empty((h, w), kdt),
            "ys": np.empty((h, w), kdt),
            "ka": np.empty((h, w), kdt),
            "kb": np.empty((h, w), kdt),
            "i32": np.empty((h, w), np.int32),
            "bins": np.empty(h * w, np.intp),
            "w64": np.empty((h, w), np.float64),
        }

    def cached(self, compiled: bool) -> dict[str, np.ndarray]:
        """The buffers kept from frame to frame (hold :attr:`lock` while using them)."""
        if compiled not in self._cached:
            self._cached[compiled] = self.buffers(compiled)
        return self._cached[compiled]


@dataclass(frozen=True)
class _ImageOrder:
    """The per-column tables of a :class:`_Geometry` in image order, as the kernel reads the frame."""

    a: np.ndarray  # (w,) float64
    ax: np.ndarray  # (w,) float32
    hi: np.ndarray  # (w,) float32
    by: np.ndarray  # (h,) float32


@dataclass(frozen=True, eq=False)
class _Geometry:
    """Per-(camera, params) tables, cached: they only depend on pixel coordinates and bounds.

    Every per-column table is in *scatter order* (see :func:`_scatter_block`), the order in which the
    frame's pixels are processed."""

    block: int  # columns of a row are visited as (block, width / block) transposed
    a: np.ndarray  # (w,) float64 (u - cx) / fx of the kept columns, scatter order
    b: np.ndarray  # (h,) float64 (v - cy) / fy of the kept rows
    lo: np.ndarray  # (h, w) float32 lower depth bound (inRange wants arrays of the frame's size)
    hi: np.ndarray  # (h, w) float32 upper depth bound: min(max_range, lateral_limit / |a|)
    ax: np.ndarray  # (w,) a / leaf: z * ax = optical x in voxels (broadcast along rows)
    by: np.ndarray  # (h, 1) b / leaf: z * by = optical y in voxels (broadcast along columns)
    inv_leaf: float
    trash: np.ndarray  # (h, w) key_dtype: bins of z-slot 0 (no kept voxel) for rejected pixels
    shape: tuple[int, int, int]  # key ranges (x, y, z) after offsetting to >= 0
    weights: tuple[float, float, float]  # bin = kx * wx + ky * wy + kz + c (exact in key_dtype)
    key_dtype: type
    pack: float  # power of two > any voxel's sum of z: one bincount gives count and sum
    workspace: _Workspace

    @property
    def n_bins(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @functools.cached_property
    def image_order(self) -> _ImageOrder:
        """The kernel's tables: it reads the frame in image order and sums in scatter order itself."""
        w = len(self.a)
        order = _to_scatter_order(np.arange(w)[None, :], self.block, np.empty((1, w), np.intp))[0]

        def unpermute(table: np.ndarray) -> np.ndarray:
            out = np.empty_like(table)
            out[order] = table
            return out

        return _ImageOrder(
            unpermute(self.a), unpermute(self.ax), unpermute(self.hi[0]), self.by[:, 0].astype(np.float32)
        )


def _scatter_block(width: int) -> int:
    """Columns per block of the scatter order: the largest divisor of ``width`` that is <= 16 and <
    ``width`` (1, image order, for a prime width).

    A row is visited as ``row.reshape(block, width // block).T``: neighbouring pixels in that order are
    ``width // block`` columns apart (53 at 848 wide: more than a 5 cm voxel spans at 0.5 m), so the
    scatter-adds of consecutive pixels go to different voxels and do not wait on each other (in image
    order a voxel's ~20-40 pixels in a row are added one after another into the same bin).
    """
    divisors = [d for d in range(1, min(16, width - 1) + 1) if width % d == 0]
    return max(divisors, default=1)


def _to_scatter_order(image: np.ndarray, block: int, out: np.ndarray) -> np.ndarray:
    """Copy ``image`` (h, w) into ``out`` with each row's columns in scatter order."""
    h, w = image.shape
    np.copyto(
        out.reshape(h, w // block, block),
        image.reshape(h, block, w // block).transpose(0, 2, 1),
        casting="unsafe",
    )
    return out


@functools.lru_cache(maxsize=4)
def _geometry(intrinsics: CameraIntrinsics, params: FilterParams, block: int | None = None) -> _Geometry:
    """The tables for ``block`` columns per scatter block (None: :func:`_scatter_block`; 1: image order)."""
    s = params.stride
    u = np.arange(0, intrinsics.width, s, dtype=np.float64)
    v = np.arange(0, intrinsics.height, s, dtype=np.float64)
    block = _scatter_block(len(u)) if block is None else block
    u = _to_scatter_order(u[None, :], block, np.empty((1, len(u))))[0]
    a = (u - intrinsics.cx) / intrinsics.fx
    b = (v - intrinsics.cy) / intrinsics.fy
    h, w = len(v), len(u)
    leaf = params.voxel_size
    with np.errstate(divide="ignore"):
        z_lateral = params.lateral_limit / np.abs(a)
    hi_col = np.minimum(params.max_range, z_lateral)
    lo_val = params.min_range if params.min_range > 0.0 else float(np.finfo(np.float32).tiny)  # > 0
    # Key ranges, with a margin of 2 for float32 rounding at the bounds.
    x_max = min(params.lateral_limit, params.max_range * float(np.abs(a).max()))
    y_max = params.max_range * float(np.abs(b).max())
    nx_half = math.ceil(x_max / leaf) + 2
    ny_half = math.ceil(y_max / leaf) + 2
    nz = math.ceil(params.max_range / leaf) + 4  # z-slot 0 is trash; kept z-keys 0 .. max_range / leaf
    shape = (2 * nx_half + 1, 2 * ny_half + 1, nz + 1)
    wy = float(shape[2])
    wx = float(shape[1] * shape[2])
    const = nx_half * wx + ny_half * wy + 1.0
    total = shape[0] * shape[1] * shape[2]
    if total >= 1 << 52:
        raise ValueError(f"voxel_size {leaf} m is too fine for max_range {params.max_range} m")
    key_dtype = np.float32 if total < (1 << 23) else np.float64
    return _Geometry(
        block=block,
        a=a,
        b=b,
        lo=np.full((h, w), lo_val, dtype=np.float32),
        hi=np.broadcast_to(hi_col.astype(np.float32), (h, w)).copy(),
        ax=(a / leaf).astype(key_dtype),
        by=(b / leaf).astype(key_dtype)[:, None],
        inv_leaf=1.0 / leaf,
        trash=_trash_bins(h, w, shape, key_dtype),
        shape=shape,
        weights=(wx, wy, const),
        key_dtype=key_dtype,
        pack=2.0 ** math.ceil(math.log2(2.0 * h * w * params.max_range + 2.0)),
        workspace=_Workspace(h, w, key_dtype, total),
    )


def _trash_bins(h: int, w: int, shape: tuple[int, int, int], key_dtype: type) -> np.ndarray:
    """Bin (u mod nx, v mod ny, 0) for pixel (u, v): z-slot 0 is below every kept voxel's z-key."""
    ix = np.arange(w) % shape[0]
    iy = np.arange(h) % shape[1]
    trash = (ix[None, :] * shape[1] + iy[:, None]) * shape[2]
    return trash.astype(key_dtype)


def _ground_rows(
    a: np.ndarray, b: np.ndarray, z_lo: float, rotation_z: np.ndarray, height: float, params: FilterParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Where the ground mask world z > ground_mask cuts the frame: world z = height + z * g(u, v), g
    linear in a, b. Returns (rows it accepts whole, rows it rejects whole, g per row, g per column,
    c): a pixel of the other rows is kept where z * (g_row + g_col), in float32, > float32(c)."""
    c = params.ground_mask - height
    r20, r21, r22 = (float(x) for x in rotation_z)
    g_row = r21 * b + r22
    ga = r20 * a
    g_min = g_row + float(ga.min())
    g_max = g_row + float(ga.max())
    z_hi = params.max_range
    # z * g is increasing in g (z > 0) and linear in z: test the corners of [z_lo, z_hi] x [g_min, g_max].
    row_pass = (z_lo * g_min > c) & (z_hi * g_min > c)
    row_fail = (z_lo * g_max <= c) & (z_hi * g_max <= c)
    return row_pass, row_fail, g_row, ga, c


def _apply_ground_mask(
    mask: np.ndarray,
    z: np.ndarray,
    geo: _Geometry,
    rotation_z: np.ndarray,
    height: float,
    params: FilterParams,
) -> None:
    """Clear ``mask`` where world z <= ground_mask (see :func:`_ground_rows`)."""
    row_pass, row_fail, g_row, ga, c = _ground_rows(
        geo.a, geo.b, float(geo.lo[0, 0]), rotation_z, height, params
    )
    mask[row_fail] = 0
    test = np.flatnonzero(~(row_pass | row_fail))
    if len(test) == 0:
        return
    r0, r1 = int(test[0]), int(test[-1]) + 1  # contiguous: g_row is monotone in the row index
    g = (g_row[r0:r1, None] + ga[None, :]).astype(np.float32)
    with np.errstate(invalid="ignore"):
        keep = z[r0:r1] * g > np.float32(c)
    mask[r0:r1] *= keep.view(np.uint8)


def filter_frame(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_optical: np.ndarray,  # noqa: N803  (the conventional name of a transform)
    params: FilterParams = FilterParams(),
    *,
    compiled: bool = True,
) -> np.ndarray:
    """The paper's filtered cloud P_c of one depth frame, in the world frame, float64 ``(M, 3)``.

    Keeps the pixels with ``min_range <= z <= max_range`` and ``|x| <= lateral_limit`` (optical frame,
    metres) and world z > ``ground_mask``; drops NaN, +-Inf and zero depth; returns the centroid of each
    occupied optical-frame voxel of edge ``voxel_size``, mapped by ``T_world_optical`` (4x4, world from
    optical). Rows are in voxel-index order. See the module docstring for how it is made fast.
    ``compiled`` runs the C kernel (:mod:`flie_bt.perception.kernels`) when it builds; False (or no C
    compiler) runs the numpy path: the same result, bit for bit.
    """
    depth = _check_depth(depth, intrinsics)
    transform = np.asarray(T_world_optical, dtype=np.float64)
    if transform.shape != (4, 4):
        raise ValueError(f"T_world_optical must be 4x4, got {transform.shape}")
    geo = _geometry(intrinsics, params)
    s = params.stride
    z = depth[::s, ::s] if s > 1 else depth
    rotation, translation = transform[:3, :3], transform[:3, 3]

    lib = kernels.library() if compiled and geo.n_bins <= _MAX_KERNEL_BINS else None
    run = _filter if lib is None else functools.partial(_filter_compiled, lib)
    ws = geo.workspace
    if ws.lock.acquire(blocking=False):
        try:
            return run(z, geo, rotation, translation, params, ws.cached(lib is not None))
        finally:
            ws.lock.release()
    return run(z, geo, rotation, translation, params, ws.buffers(lib is not None))


def _filter_compiled(
    lib: ctypes.CDLL,
    depth: np.ndarray,
    geo: _Geometry,
    rotation: np.ndarray,
    translation: np.ndarray,
    params: FilterParams,
    buf: dict[str, np.ndarray],
) -> np.ndarray:
    """:func:`_filter` in one C pass (``kernels.c``: ``flie_voxel_filter``): the same bounds, keys and
    bins in the same float32 arithmetic, each voxel's float64 sums added in the same order."""
    z = depth
    if z.dtype != np.float32 or not z.flags.c_contiguous:
        z = buf["z"]
        np.copyto(z, depth, casting="unsafe")
    img = geo.image_order
    lo = float(geo.lo[0, 0])
    row_pass, row_fail, g_row, ga, c = _ground_rows(
        img.a, geo.b, lo, rotation[2], float(translation[2]), params
    )
    row_mode = np.where(row_fail, 0, np.where(row_pass, 1, 2)).astype(np.uint8)
    wx, wy, const = geo.weights
    h, w = z.shape
    out = buf["out"]
    m = lib.flie_voxel_filter(
        z.ctypes.data,
        h,
        w,
        img.ax.ctypes.data,
        img.hi.ctypes.data,
        lo,
        img.by.ctypes.data,
        geo.inv_leaf,
        row_mode.ctypes.data,
        g_row.ctypes.data,
        ga.ctypes.data,
        c,
        int(wx),
        int(wy),
        int(const),
        geo.n_bins,
        geo.block,
        buf["acc"].ctypes.data,
        buf["occupied"].ctypes.data,
        buf["key"].ctypes.data,
        buf["xs"].ctypes.data,
        buf["ys"].ctypes.data,
        buf["zs"].ctypes.data,
        params.voxel_size,
        geo.pack,
        out.ctypes.data,
    )
    return out[:m] @ rotation.T + translation


def _filter(
    depth: np.ndarray,
    geo: _Geometry,
    rotation: np.ndarray,
    translation: np.ndarray,
    params: FilterParams,
    buf: dict[str, np.ndarray],
) -> np.ndarray:
    # 0. The frame as float32 in scatter order (the one copy of it; every table is in that order too).
    z = _to_scatter_order(depth, geo.block, buf["z"])
    # 1. Range + lateral bounds (and NaN/Inf/0) in one pass, then the ground mask.
    mask = cv2.inRange(z, geo.lo, geo.hi, dst=buf["mask"])
    _apply_ground_mask(mask, z, geo, rotation[2], float(translation[2]), params)
    zk = z if geo.key_dtype is np.float32 else z.astype(np.float64)
    xs = np.multiply(zk, geo.ax, out=buf["xs"])  # optical x / leaf
    ys = np.multiply(zk, geo.by, out=buf["ys"])  # optical y / leaf
    bins = _voxel_bins(zk, xs, ys, mask, geo, buf)
    return _centroids(zk, xs, ys, bins, geo, rotation, translation, params, buf["w64"])


def _voxel_bins(
    zk: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    mask: np.ndarray,
    geo: _Geometry,
    buf: dict[str, np.ndarray],
) -> np.ndarray:
    """Voxel index per pixel, flat intp: ``(floor(x / leaf), floor(y / leaf), floor(z / leaf))`` combined
    into one bin number (integers, exact in key_dtype). Rejected pixels (NaN and Inf included) go to the
    "trash" bins of z-slot 0, which no kept voxel uses; their sums are never read."""
    kz = np.multiply(zk, geo.inv_leaf, out=buf["ka"])
    np.floor(kz, out=kz)
    ky = np.floor(ys, out=buf["kb"])
    wx, wy, const = geo.weights
    key = cv2.addWeighted(ky, wy, kz, 1.0, const, dst=kz)
    kx = np.floor(xs, out=ky)
    key = cv2.scaleAdd(kx, wx, key, dst=key)
    # The trash bins vary along rows and columns: runs of scatter-adds into one bin are serialised by
    # the CPU, and a frame can be more than half rejected pixels.
    cv2.copyTo(geo.trash, cv2.bitwise_not(mask, dst=buf["rejected"]), key)
    bins = buf["bins"]
    if geo.key_dtype is np.float32:  # bins < 2^23: via int32, faster than float32 -> int64 at once
        np.copyto(buf["i32"], key, casting="unsafe")
        key = buf["i32"]
    np.copyto(bins.reshape(key.shape), key, casting="unsafe")
    return bins


def _centroids(
    zk: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    bins: np.ndarray,
    geo: _Geometry,
    rotation: np.ndarray,
    translation: np.ndarray,
    params: FilterParams,
    weights: np.ndarray,
) -> np.ndarray:
    """Per-voxel sums by scatter-add (np.bincount wants float64 weights), centroids in the world frame.

    Count and sum of z share one pass as count * pack + sum z (exact split: every voxel's sum of z <
    pack / 2), then the sums of x and y. Kept voxels are the bins outside z-slot 0 with a count
    (NaN >= is False)."""
    np.copyto(weights, zk)  # then in place: faster than one mixed-type np.add
    weights += geo.pack
    nbins = geo.shape[0] * geo.shape[1] * geo.shape[2]
    if nbins <= _MAX_DENSE_BINS:
        labels, occupied = bins, None
    else:  # fine leaf over a long range: number the occupied bins by sorting instead
        occupied, labels = np.unique(bins, return_inverse=True)
        labels = labels.reshape(-1)
        nbins = len(occupied)
    packed = np.bincount(labels, weights=weights.reshape(-1), minlength=nbins)
    keep = np.flatnonzero(packed >= 0.5 * geo.pack)
    bin_ids = keep if occupied is None else occupied[keep]
    keep = keep[bin_ids % geo.shape[2] != 0]  # z-slot 0 holds the rejected pixels
    if len(keep) == 0:
        return np.empty((0, 3))
    n = np.floor(packed[keep] / geo.pack + 0.25)
    sum_z = packed[keep] - n * geo.pack
    np.copyto(weights, xs)
    sum_x = np.bincount(labels, weights=weights.reshape(-1), minlength=nbins)[keep]
    np.copyto(weights, ys)
    sum_y = np.bincount(labels, weights=weights.reshape(-1), minlength=nbins)[keep]
    leaf = params.voxel_size
    centroids = np.column_stack((sum_x * leaf, sum_y * leaf, sum_z)) / n[:, None]
    return centroids @ rotation.T + translation
