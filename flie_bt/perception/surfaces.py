"""The surface ledger: which surfaces the camera has seen, and which of them it has inspected.

The view planner is map-free (the paper): each view pose comes from the current frame's P_c, and the
loop goes where the nearest point leads. Where that never leads (the inner faces of a pocket between
the members of a cluster, whose mouth the loop passes), a surface is seen from farther than P_c's
range, and never inspected. The ledger keeps that account, so that once a structure is finished a
look-back (:mod:`flie_bt.planning.look_back`) can fly to what it missed; no view of the loop is ever
taken from it.

* **Seen**: every frame's points out to ``seen_range`` (a longer-range filter of the same frame, voxels
  of ``voxel_size``), each voxel with the number of frames that saw it (one frame counts once: a
  surface is seen frame after frame, a depth outlier rarely twice in the same voxel) and the sum of the
  horizontal unit directions from it to the cameras that saw it: the side its surface faces.
* **Inspected**: the voxels of every P_c (what the run's cloud holds).

Storage: sorted voxel keys with their counts and direction sums, merged from an append buffer every
``compact_points`` points (one ``np.unique``), ~30 bytes per seen voxel: surfaces only, so a mission
round a 10 x 10 x 3 m cluster stays under 1 MB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["VOXEL_SIZE", "SurfaceLedger"]

VOXEL_SIZE = 0.1  # m: a surface voxel (the safety map's, and the run's coverage tolerance)

_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1


@dataclass
class _Merged:
    keys: np.ndarray  # (N,) int64, sorted, unique
    counts: np.ndarray  # (N,) int32: frames that saw the voxel
    facing: np.ndarray  # (N, 2) float: sum of horizontal unit directions to the cameras


def _member(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """Which ``keys`` are in ``sorted_keys`` (sorted, non-empty)."""
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return sorted_keys[at] == keys


def _empty() -> _Merged:
    return _Merged(np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros((0, 2)))


class SurfaceLedger:
    """Seen and inspected surface voxels of a mission (see the module docstring)."""

    def __init__(self, voxel_size: float = VOXEL_SIZE, compact_points: int = 200_000) -> None:
        if not voxel_size > 0:
            raise ValueError(f"voxel_size must be > 0, got {voxel_size!r}")
        self.voxel_size = float(voxel_size)
        self.compact_points = int(compact_points)
        self.frames = 0
        self._seen = _empty()
        self._inspected = np.zeros(0, np.int64)
        self._pending: list[_Merged] = []
        self._pending_inspected: list[np.ndarray] = []
        self._pending_points = 0

    # -- keys ----------------------------------------------------------------------------------------
    def keys_of(self, points: np.ndarray) -> np.ndarray:
        """Voxel keys (int64) of world ``points`` (N, 3)."""
        idx = np.floor(np.asarray(points, dtype=float).reshape(-1, 3) / self.voxel_size).astype(np.int64)
        idx = (idx + _OFFSET) & _MASK
        return (idx[:, 0] << (2 * _BITS)) | (idx[:, 1] << _BITS) | idx[:, 2]

    def centres_of(self, keys: np.ndarray) -> np.ndarray:
        """World centres (N, 3) of voxel ``keys``."""
        k = np.asarray(keys, dtype=np.int64)
        idx = np.stack([(k >> (2 * _BITS)) & _MASK, (k >> _BITS) & _MASK, k & _MASK], axis=1) - _OFFSET
        return (idx + 0.5) * self.voxel_size

    # -- filling -------------------------------------------------------------------------------------
    def add_frame(self, origin: np.ndarray, seen: np.ndarray, inspected: np.ndarray) -> None:
        """One frame: its points to the seen range (world, (N, 3)) seen from the camera at ``origin``,
        and its P_c (``inspected``)."""
        self.frames += 1
        points = np.asarray(seen, dtype=float).reshape(-1, 3)
        if len(points):
            keys, inverse = np.unique(self.keys_of(points), return_inverse=True)
            toward = np.asarray(origin, dtype=float).reshape(3)[:2] - points[:, :2]
            length = np.linalg.norm(toward, axis=1, keepdims=True)
            unit = np.divide(toward, length, out=np.zeros_like(toward), where=length > 1e-9)
            facing = np.stack([np.bincount(inverse, unit[:, i], len(keys)) for i in range(2)], axis=1)
            norm = np.linalg.norm(facing, axis=1, keepdims=True)
            facing = np.divide(facing, norm, out=np.zeros_like(facing), where=norm > 1e-9)
            self._pending.append(_Merged(keys, np.ones(len(keys), np.int32), facing))
            self._pending_points += len(keys)
        cloud = np.asarray(inspected, dtype=float).reshape(-1, 3)
        if len(cloud):
            self._pending_inspected.append(np.unique(self.keys_of(cloud)))
            self._pending_points += len(cloud)
        if self._pending_points >= self.compact_points:
            self._compact()

    def _compact(self) -> None:
        if self._pending:
            parts = [self._seen, *self._pending]
            keys, inverse = np.unique(np.concatenate([p.keys for p in parts]), return_inverse=True)
            counts = np.bincount(inverse, np.concatenate([p.counts for p in parts]), len(keys))
            facing = np.concatenate([p.facing for p in parts])
            sums = np.stack([np.bincount(inverse, facing[:, i], len(keys)) for i in range(2)], axis=1)
            self._seen = _Merged(keys, counts.astype(np.int32), sums)
        if self._pending_inspected:
            self._inspected = np.unique(np.concatenate([self._inspected, *self._pending_inspected]))
        self._pending, self._pending_inspected, self._pending_points = [], [], 0

    # -- queries -------------------------------------------------------------------------------------
    def seen(self, min_frames: int = 1) -> np.ndarray:
        """Centres (N, 3) of the voxels seen in at least ``min_frames`` frames."""
        self._compact()
        return self.centres_of(self._seen.keys[self._seen.counts >= min_frames])

    def uninspected(self, min_frames: int = 2, tolerance: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(centres (N, 3), facing (N, 2) horizontal unit vectors) of the voxels seen in at least
        ``min_frames`` frames with no inspected voxel within ``tolerance`` voxels (26-neighbourhood for
        1: the run's coverage counts a surface point within 0.1 m of the cloud)."""
        self._compact()
        s = self._seen
        keep = s.counts >= min_frames
        keys, facing = s.keys[keep], s.facing[keep]
        if len(self._inspected) and len(keys):
            near = np.zeros(len(keys), dtype=bool)
            r = range(-tolerance, tolerance + 1)
            shifts = [(dx << (2 * _BITS)) + (dy << _BITS) + dz for dx in r for dy in r for dz in r]
            for shift in shifts:
                near |= _member(keys + shift, self._inspected)
            keys, facing = keys[~near], facing[~near]
        norm = np.linalg.norm(facing, axis=1, keepdims=True)
        facing = np.divide(facing, norm, out=np.zeros_like(facing), where=norm > 1e-9)
        return self.centres_of(keys), facing

    @property
    def nbytes(self) -> int:
        """Bytes held by the merged arrays."""
        s = self._seen
        return int(s.keys.nbytes + s.counts.nbytes + s.facing.nbytes + self._inspected.nbytes)
