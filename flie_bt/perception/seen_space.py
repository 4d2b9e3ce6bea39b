"""The seen-space map: every depth frame fused into a world-frame voxel occupancy map (free and occupied).

The view planner is map-free (the paper); the safety layer under it is not: it remembers everything the
camera has seen, at the sensor's full range, so that no reference leads into something seen before.

* **Voxels** of ``voxel_size`` (0.1 m) hold an occupancy log-odds, as OctoMap's do: a hit adds 0.9, a
  miss (a ray passed through) subtracts 0.4, clamped to [-2.0, 3.5]; > 0 is occupied, < 0 free, a voxel
  never observed is unknown. A voxel once hit needs three rays through it to become free again, so
  depth noise does not erase a surface, and a ghost point does not stay forever.
* **Far hits** are weaker: where the sensor's depth noise σ(Z) = ``depth_noise``·Z² exceeds half a voxel
  (beyond 3.16 m for the D455's 0.005/m and 0.1 m voxels) a pixel's voxel is a guess, and one frame's
  outliers (2–3 σ: 0.3–0.5 m in front of a wall seen from 5 m) would stay as obstacles where nothing
  looks again. A far hit takes a voxel that is unknown or free only to undecided (log-odds 0, neither
  free nor occupied); a second far hit (another frame: one frame counts once per voxel) or a near one
  makes it occupied. A real surface is hit frame after frame; a ghost rarely twice in the same voxel.
* **Insertion** of an 848x480 frame: every ``stride``-th pixel (6: at 6 m the pixels are 8 cm apart, under
  a voxel, so every voxel a surface covers is hit) with a depth in [min_range, max_range] marks its voxel
  occupied; points at or below ``ground_z`` (world z) are the ground, not an obstacle (take-off and landing
  need it), but their rays still carve free space. Free space: every ``free_stride``-th valid pixel's
  ray is sampled each voxel from the camera up to one voxel short of its hit. Voxels hit and passed in
  the same frame count once each (a NumPy fancy assignment of duplicates writes once), as OctoMap's
  key sets do.
* **Storage** is sparse: chunks of 16³ voxels (1.6 m cubes, 4 KiB of uint8 each) in one pool array,
  found through a dict of chunk coordinates; only chunks something was seen in exist. The pool grows by
  doubling up to ``max_memory_mb``; when full, the chunk farthest from the camera is dropped
  (:attr:`SeenSpaceMap.evicted` counts them). So memory is bounded by ``max_memory_mb`` plus ~100 B of
  dict entry per chunk; a 50 x 50 x 10 m mission seen to 6 m all round (62 x 62 x 16 m) needs 15 210
  chunks, 64 MB (``benchmarks/safety_map.py``).
* **Queries** return the occupied voxel centres in a box (cached per chunk until it changes) and the
  voxel states of a dense box (for the route search in :mod:`flie_bt.planning.routes`).

Why NumPy and not OctoMap (pyoctomap): measured in ``benchmarks/safety_map.py``, OctoMap's C++
``insertPointCloud`` is fast, but every query is one Python call per voxel (``search``), and a clearance
check needs the few thousand voxels near a segment at once; here those are a handful of array slices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.perception.camera import CameraIntrinsics

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "MapParams", "SeenSpaceMap"]

UNKNOWN, FREE, OCCUPIED = 0, -1, 1

_CHUNK_BITS = 4
_CHUNK = 1 << _CHUNK_BITS  # voxels per chunk edge
_CELLS = _CHUNK**3
_MASK = _CHUNK - 1
_EVEN = 128  # stored byte for log-odds 0; 0 is "never observed"
_HIT, _MISS = 9, -4  # log-odds steps in units of 0.1 (OctoMap: +0.85, -0.41)
_LO, _HI = _EVEN - 20, _EVEN + 35  # clamping: -2.0 .. 3.5
_OFFSET = 1 << 20  # chunk coordinates packed into one int64 key, 21 bits each


@dataclass(frozen=True)
class MapParams:
    """How frames are fused (see the module docstring)."""

    voxel_size: float = 0.1  # m
    min_range: float = 0.4  # m, nearest valid depth (the D455's)
    max_range: float = 6.0  # m, farthest depth used
    stride: int = 6  # pixel stride of the occupied endpoints
    free_stride: int = 18  # pixel stride of the free-space rays
    ground_z: float = 0.2  # m, world z at or below which a hit is the ground (not an obstacle)
    max_memory_mb: float = 200.0  # bound on the voxel storage
    depth_noise: float = 0.005  # 1/m: the sensor's σ(Z) = depth_noise·Z² (the D455's spec); 0: no far hits

    @property
    def far_range(self) -> float:
        """Depth beyond which a hit is far: σ(Z) > half a voxel."""
        if self.depth_noise <= 0:
            return math.inf
        return math.sqrt(0.5 * self.voxel_size / self.depth_noise)

    def __post_init__(self) -> None:
        if not 0.01 <= self.voxel_size <= 1.0:
            raise ValueError(f"voxel_size must be in [0.01, 1] m, got {self.voxel_size}")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.stride < 1 or self.free_stride < 1:
            raise ValueError("stride and free_stride must be >= 1")
        if self.depth_noise < 0:
            raise ValueError(f"depth_noise must be >= 0, got {self.depth_noise}")
        if self.max_memory_mb * 2**20 < 16 * _CELLS:
            raise ValueError(f"max_memory_mb {self.max_memory_mb} is too small (>= 64 KiB)")


class SeenSpaceMap:
    """A sparse, bounded voxel occupancy map fed by depth frames (see the module docstring)."""

    def __init__(self, params: MapParams | None = None) -> None:
        self.params = params if params is not None else MapParams()
        self.res = float(self.params.voxel_size)
        self.max_chunks = int(self.params.max_memory_mb * 2**20) // _CELLS
        self._pool = np.zeros((min(256, self.max_chunks), _CELLS), dtype=np.uint8)
        self._chunk_of_slot = np.zeros((len(self._pool), 3), dtype=np.int64)
        self._slots: dict[int, int] = {}
        self._cache: dict[int, np.ndarray] = {}  # slot -> occupied voxel centres (K, 3), until it changes
        self._balls: dict[float, np.ndarray] = {}  # radius -> voxel offsets (mark_free)
        self._updates = 0  # writes so far: mark_free skips a repeat with nothing written in between
        self._last_free: tuple[tuple[int, ...], float, int] | None = None
        self._rays: dict[tuple[CameraIntrinsics, int], np.ndarray] = {}
        self.frames = 0
        self.evicted = 0

    # ------------------------------------------------------------------------------------- memory
    @property
    def nbytes(self) -> int:
        """Bytes held by the voxel storage (the bounded part)."""
        return int(self._pool.nbytes + self._chunk_of_slot.nbytes)

    @property
    def chunks(self) -> int:
        """Chunks in use."""
        return len(self._slots)

    # ------------------------------------------------------------------------------------- insertion
    def insert_depth(
        self,
        depth: np.ndarray,
        intrinsics: CameraIntrinsics,
        T_world_optical: np.ndarray,  # noqa: N803 (the project's name for a camera pose)
    ) -> tuple[int, int]:
        """Fuse one z-depth frame (metres; 0/NaN/Inf invalid). Returns (occupied hits, free samples)."""
        prm = self.params
        pose = np.asarray(T_world_optical, dtype=float)
        origin = pose[:3, 3]
        ru, rv = self._ray_table(intrinsics, prm.stride)  # optical x/z and y/z per strided pixel
        z = np.asarray(depth, dtype=np.float32)[:: prm.stride, :: prm.stride]
        with np.errstate(invalid="ignore"):
            valid = (z >= prm.min_range) & (z <= prm.max_range)  # False for NaN
        self.frames += 1
        if not valid.any():
            return 0, 0
        zv = z[valid].astype(float)
        xo, yo = ru[valid] * zv, rv[valid] * zv
        r = pose[:3, :3]
        world = [xo * r[i, 0] + yo * r[i, 1] + zv * r[i, 2] + origin[i] for i in range(3)]
        step = max(1, prm.free_stride // prm.stride)
        keep = np.zeros_like(valid)
        keep[::step, ::step] = True
        sub = keep[valid]
        free = self._free_samples(origin, [w[sub] for w in world])
        if len(free[0]):
            self._update(free, _MISS, origin)
        above = world[2] > prm.ground_z
        self._hit([w[above] for w in world], zv[above], origin)
        return int(above.sum()), len(free[0])

    def insert_points(self, origin: np.ndarray, points: np.ndarray) -> None:
        """Fuse world-frame hits seen from ``origin`` (a point cloud sensor; same rules as a frame)."""
        origin = np.asarray(origin, dtype=float).reshape(3)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.frames += 1
        free = self._free_samples(origin, [points[:, i] for i in range(3)])
        if len(free[0]):
            self._update(free, _MISS, origin)
        hits = points[points[:, 2] > self.params.ground_z]
        self._hit([hits[:, i] for i in range(3)], np.linalg.norm(hits - origin, axis=1), origin)

    def _hit(self, hits: list[np.ndarray], ranges: np.ndarray, origin: np.ndarray) -> None:
        """Mark ``hits`` (seen at ``ranges``) hit: near ones fully, far ones tentatively."""
        far = ranges > self.params.far_range
        for part, tentative in ((~far, False), (far, True)):
            if part.any():
                self._update([h[part] for h in hits], _HIT, origin, tentative)

    def mark_free(self, center: np.ndarray, radius: float) -> None:
        """Mark the voxels within ``radius`` of ``center`` certainly free (where the vehicle's body is)."""
        c = np.asarray(center, dtype=float).reshape(3)
        base = np.floor(c / self.res).astype(np.int64)
        again = (tuple(base.tolist()), radius, self._updates)
        if again == self._last_free:
            return  # the same voxels, nothing written since: they are free already
        offsets = self._ball(radius)
        self._update_coords([offsets[:, i] + base[i] for i in range(3)], None, c)
        self._last_free = (again[0], radius, self._updates)

    def _ball(self, radius: float) -> np.ndarray:
        """Voxel offsets whose centres lie within ``radius`` (+ half a voxel) of a voxel's centre
        (kept per radius: the safety layer marks the body free every control step)."""
        ball = self._balls.get(radius)
        if ball is None:
            n = math.ceil(radius / self.res)
            axis = np.arange(-n, n + 1)
            grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
            ball = self._balls[radius] = grid[
                np.linalg.norm(grid * self.res, axis=1) <= radius + 0.5 * self.res
            ]
        return ball

    def _free_samples(self, origin: np.ndarray, ends: list[np.ndarray]) -> list[np.ndarray]:
        """Points each voxel along the rays from ``origin`` to ``ends``, stopping a voxel short."""
        offset = [e - o for e, o in zip(ends, origin, strict=True)]
        length = np.sqrt(offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2)
        counts = np.maximum(np.floor(length / self.res).astype(np.int64) - 1, 0)
        total = int(counts.sum())
        if total == 0:
            return [np.zeros(0)] * 3
        ray = np.repeat(np.arange(len(counts)), counts)
        first = np.repeat(np.cumsum(counts) - counts, counts)
        t = (np.arange(total) - first + 0.5) * (self.res / length)[ray]
        return [o + d[ray] * t for o, d in zip(origin, offset, strict=True)]

    def _ray_table(self, intrinsics: CameraIntrinsics, stride: int) -> tuple[np.ndarray, np.ndarray]:
        key = (intrinsics, stride)
        table = self._rays.get(key)
        if table is None:
            u = np.arange(0, intrinsics.width, stride, dtype=float)
            v = np.arange(0, intrinsics.height, stride, dtype=float)
            uu, vv = np.meshgrid(u, v)
            table = ((uu - intrinsics.cx) / intrinsics.fx, (vv - intrinsics.cy) / intrinsics.fy)
            self._rays[key] = table
        return table

    def _update(
        self, points: list[np.ndarray], delta: int | None, origin: np.ndarray, tentative: bool = False
    ) -> None:
        inv = 1.0 / self.res
        self._update_coords([np.floor(p * inv).astype(np.int64) for p in points], delta, origin, tentative)

    def _update_coords(
        self, coords: list[np.ndarray], delta: int | None, origin: np.ndarray, tentative: bool = False
    ) -> None:
        """Add ``delta`` to the voxels at ``coords`` (None: set them certainly free), once each; a
        ``tentative`` (far) hit takes an unknown or free voxel only to undecided. The cached occupied
        centres of a chunk are dropped only when one of its voxels changed sides."""
        flat = self._flat(coords, origin, create=True)
        self._updates += 1
        pool = self._pool.reshape(-1)
        old = pool[flat]
        if delta is None:
            pool[flat] = _LO
            changed = old > _EVEN
        else:
            wide = old.astype(np.int16)
            new = np.clip(np.where(wide == 0, _EVEN, wide) + delta, _LO, _HI)
            if tentative:  # unknown (stored 0) or free: only to undecided
                new = np.where(wide < _EVEN, _EVEN, new)
            new = new.astype(np.uint8)
            pool[flat] = new
            changed = (old > _EVEN) != (new > _EVEN)
        if changed.any():
            for slot in np.unique(flat[changed] // _CELLS).tolist():
                self._cache.pop(slot, None)

    # ------------------------------------------------------------------------------------- chunks
    def _flat(self, coords: list[np.ndarray], origin: np.ndarray | None, create: bool) -> np.ndarray:
        """Pool indices of voxel ``coords`` (ix, iy, iz); -1 where the chunk does not exist (and
        ``create`` is off)."""
        chunk = [c >> _CHUNK_BITS for c in coords]
        lo = [int(c.min()) for c in chunk]
        ext = [int(c.max()) - low + 1 for c, low in zip(chunk, lo, strict=True)]
        local = ((chunk[0] - lo[0]) * ext[1] + (chunk[1] - lo[1])) * ext[2] + (chunk[2] - lo[2])
        size = ext[0] * ext[1] * ext[2]
        present = np.flatnonzero(np.bincount(local, minlength=size))
        table = np.full(size, -1, dtype=np.int64)
        cx, rest = np.divmod(present, ext[1] * ext[2])
        cy, cz = np.divmod(rest, ext[2])
        keep: set[int] = set()
        columns = (present.tolist(), (cx + lo[0]).tolist(), (cy + lo[1]).tolist(), (cz + lo[2]).tolist())
        for index, x, y, z in zip(*columns, strict=True):
            key = _key(x, y, z)
            slot = self._slots.get(key)
            if slot is None and create:
                slot = self._allocate(key, (x, y, z), origin, keep)
            if slot is not None:
                table[index] = slot
                keep.add(slot)
        slots = table[local]
        cell = ((coords[0] & _MASK) << (2 * _CHUNK_BITS)) | ((coords[1] & _MASK) << _CHUNK_BITS)
        cell |= coords[2] & _MASK
        return np.where(slots >= 0, slots * _CELLS + cell, -1)

    def _allocate(
        self, key: int, chunk: tuple[int, int, int], origin: np.ndarray | None, keep: set[int]
    ) -> int:
        """A slot for a new chunk: an unused one, a grown pool's, or the farthest chunk's."""
        if len(self._slots) < len(self._pool):
            slot = len(self._slots)
        elif len(self._pool) < self.max_chunks:
            size = min(2 * len(self._pool), self.max_chunks)
            pool = np.zeros((size, _CELLS), dtype=np.uint8)
            pool[: len(self._pool)] = self._pool
            where = np.zeros((size, 3), dtype=np.int64)
            where[: len(self._pool)] = self._chunk_of_slot
            slot = len(self._pool)
            self._pool, self._chunk_of_slot = pool, where
        else:
            slot = self._evict(origin, keep)
        self._pool[slot] = 0
        self._chunk_of_slot[slot] = chunk
        self._slots[key] = slot
        return slot

    def _evict(self, origin: np.ndarray | None, keep: set[int]) -> int:
        """Drop the chunk farthest from ``origin`` (not one this update uses); return its slot."""
        centres = (self._chunk_of_slot + 0.5) * (_CHUNK * self.res)
        d = np.linalg.norm(centres - (np.zeros(3) if origin is None else origin), axis=1)
        if len(keep) >= len(d):
            raise MemoryError(
                f"one frame touches more than the {self.max_chunks} chunks max_memory_mb "
                f"{self.params.max_memory_mb} allows; raise it"
            )
        if keep:
            d[list(keep)] = -1.0
        slot = int(np.argmax(d))
        x, y, z = self._chunk_of_slot[slot].tolist()
        del self._slots[_key(x, y, z)]
        self._cache.pop(slot, None)
        self.evicted += 1
        return slot

    # ------------------------------------------------------------------------------------- queries
    def states(self, points: np.ndarray) -> np.ndarray:
        """OCCUPIED / FREE / UNKNOWN for each world point (N, 3)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(points):
            return np.zeros(0, dtype=np.int8)
        inv = 1.0 / self.res
        flat = self._flat([np.floor(points[:, i] * inv).astype(np.int64) for i in range(3)], None, False)
        value = np.zeros(len(points), dtype=np.int16)
        ok = flat >= 0
        value[ok] = self._pool.reshape(-1)[flat[ok]]
        out = np.zeros(len(points), dtype=np.int8)
        out[value > _EVEN] = OCCUPIED
        out[(value > 0) & (value < _EVEN)] = FREE
        return out

    def occupied_in(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Centres (K, 3) of the occupied voxels whose centre lies in the box [lower, upper]."""
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        size = _CHUNK * self.res
        lo = np.floor(lower / size).astype(np.int64)
        hi = np.floor(upper / size).astype(np.int64)
        parts = []
        for x in range(int(lo[0]), int(hi[0]) + 1):
            for y in range(int(lo[1]), int(hi[1]) + 1):
                for z in range(int(lo[2]), int(hi[2]) + 1):
                    slot = self._slots.get(_key(x, y, z))
                    if slot is not None:
                        parts.append(self._occupied(slot))
        if not parts:
            return np.zeros((0, 3))
        centres = np.concatenate(parts)
        inside = np.all((centres >= lower) & (centres <= upper), axis=1)
        return centres[inside]

    def _occupied(self, slot: int) -> np.ndarray:
        centres = self._cache.get(slot)
        if centres is None:
            cells = np.flatnonzero(self._pool[slot] > _EVEN)
            local = np.stack(
                [cells >> (2 * _CHUNK_BITS), (cells >> _CHUNK_BITS) & _MASK, cells & _MASK], axis=1
            )
            centres = (self._chunk_of_slot[slot] * _CHUNK + local + 0.5) * self.res
            self._cache[slot] = centres
        return centres

    def occupied_count(self) -> int:
        """Occupied voxels in the whole map."""
        used = np.fromiter(self._slots.values(), dtype=np.int64, count=len(self._slots))
        return int(np.count_nonzero(self._pool[used] > _EVEN)) if len(used) else 0


def _key(x: int, y: int, z: int) -> int:
    """One int for a chunk's coordinates (21 bits each)."""
    return ((x + _OFFSET) << 42) | ((y + _OFFSET) << 21) | (z + _OFFSET)
