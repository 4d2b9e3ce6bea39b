"""World files: structures of EverBlock-like modular blocks, a ground plane and the MAV's start pose.

A world is data a user writes (YAML, see ``docs/worlds.md``). Structures are lists of boxes, written one
by one (``blocks``) or with compact primitives (``walls`` of blocks with missing ones, ``towers``). The
loader expands the primitives into boxes and computes each structure's ground truth for the metrics:
its volume (exact: blocks may touch but not overlap, which the loader checks) and samples of its exposed
surface. Bad files get the mission loader's errors (file, line, column, key path, nearest valid key),
reusing :mod:`flie_bt.config.errors` and :mod:`flie_bt.config.marked_yaml`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.config.errors import Mark, MissionError, MissionErrors, suggest
from flie_bt.config.marked_yaml import MarkedDict, MarkedList, load_yaml, load_yaml_text

#: The default block: a 0.6 x 0.3 x 0.3 m brick (EverBlock's 2-ft block, rounded to metric).
DEFAULT_BLOCK = (0.6, 0.3, 0.3)
#: Limits that keep a typo (``length: 1e9``, ``block_height: 1e-9``) from becoming millions of bodies or
#: coordinates PyBullet cannot represent: blocks in a world, |coordinate| (m), block size (m), ground (m).
MAX_BLOCKS = 2000
MAX_COORDINATE = 1000.0
MIN_SIZE, MAX_SIZE = 1e-3, 100.0
MAX_GROUND = 10_000.0
MAX_SEED = 2**31 - 1
MAX_OVERLAP_ERRORS = 20  # listed one by one; the rest are counted
_TOUCH = 1e-6  # m: boxes closer than this to overlapping are "touching", not overlapping


def box_signed_distances(
    points: np.ndarray, centers: np.ndarray, halves: np.ndarray, yaws: np.ndarray
) -> np.ndarray:
    """Signed distance (m) from each point (N, 3) to each box (K centres, half sizes, yaws about +z):
    (N, K), negative inside. One formula for :meth:`Box.signed_distance` and the backend's
    :class:`~flie_bt.backends.pybullet.clearance.Clearance` (which adds the ground)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    halves = np.asarray(halves, dtype=float).reshape(-1, 3)
    yaws = np.asarray(yaws, dtype=float).reshape(-1)
    c, s = np.cos(yaws), np.sin(yaws)
    d = np.asarray(points, dtype=float).reshape(-1, 1, 3) - centers
    local = np.stack((c * d[..., 0] + s * d[..., 1], c * d[..., 1] - s * d[..., 0], d[..., 2]), axis=-1)
    q = np.abs(local) - halves
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


@dataclass(frozen=True)
class Box:
    """One block: centre (m, world), full size (m, along its own x, y, z) and yaw about +z (rad)."""

    center: np.ndarray
    size: np.ndarray
    yaw: float = 0.0
    texture: str = "pattern"  # "pattern" (ORB finds features) or "plain"
    color: tuple[float, float, float] | None = None  # base colour (0..1); None: picked from the seed

    @property
    def volume(self) -> float:
        """Volume in m³."""
        return float(np.prod(self.size))

    @property
    def rotation(self) -> np.ndarray:
        """World-from-box rotation (yaw only)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def corners(self) -> np.ndarray:
        """The eight corners, (8, 3) world."""
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return self.center + (signs * self.size / 2.0) @ self.rotation.T

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) from each point (N, 3) to the box surface: negative inside."""
        return box_signed_distances(points, self.center, self.size / 2.0, np.array([self.yaw]))[:, 0]


@dataclass(frozen=True)
class SurfaceSamples:
    """Points on a structure's exposed surface, their outward normals and the area each stands for."""

    points: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3)
    area: np.ndarray  # (N,) m²

    @property
    def total_area(self) -> float:
        """Exposed area in m²."""
        return float(self.area.sum())


@dataclass(frozen=True)
class Structure:
    """A named set of blocks; its ground truth is computed from them."""

    name: str
    boxes: tuple[Box, ...]
    seed: int = 0  # texture seed: the same seed gives the same textures

    @property
    def volume(self) -> float:
        """Ground-truth volume (m³): the sum of the blocks' volumes (the loader rejects overlaps)."""
        return float(sum(b.volume for b in self.boxes))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (min, max), each (3,)."""
        corners = np.vstack([b.corners() for b in self.boxes])
        return corners.min(axis=0), corners.max(axis=0)

    @property
    def height(self) -> float:
        """Top of the highest block (m)."""
        return float(self.bounds[1][2])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point (N, 3) to the structure (0 inside a block)."""
        d = np.min([b.signed_distance(points) for b in self.boxes], axis=0)
        return np.maximum(d, 0.0)

    def surface_samples(self, spacing: float = 0.05, ground: float | None = 0.0) -> SurfaceSamples:
        """Sample the exposed faces on a grid of about ``spacing`` metres.

        A face point is dropped when it lies on or inside another block of the structure (faces that
        touch are interior) or on the ground plane at height ``ground`` (None keeps bottom faces).
        """
        pts, nrm, area = [], [], []
        for box in self.boxes:
            p, n, a = _box_face_samples(box, spacing)
            pts.append(p)
            nrm.append(n)
            area.append(a)
        points, normals, areas = np.vstack(pts), np.vstack(nrm), np.concatenate(area)
        keep = np.ones(len(points), dtype=bool)
        owner = np.concatenate([np.full(len(p), i) for i, p in enumerate(pts)])
        tol = 1e-4
        for i, box in enumerate(self.boxes):
            others = owner != i
            keep[others] &= box.signed_distance(points[others]) > tol
        if ground is not None:
            keep &= ~((np.abs(points[:, 2] - ground) < tol) & (normals[:, 2] < -0.5))
        return SurfaceSamples(points[keep], normals[keep], areas[keep])


@dataclass(frozen=True)
class StartPose:
    """Where the MAV sits before take-off: position (m, the body centre's xy; z of the ground) and yaw."""

    position: np.ndarray
    yaw: float = 0.0


@dataclass(frozen=True)
class World:
    """Everything the simulation and the metrics need to know about a world file."""

    name: str
    structures: tuple[Structure, ...]
    start: StartPose
    ground_size: tuple[float, float] = (30.0, 30.0)
    ground_texture: bool = True
    seed: int = 0
    source: str = "<memory>"
    metadata: dict[str, Any] = field(default_factory=dict)
    #: The box a mission flown in this world should stay in, (lower, upper) world ENU corners, or None.
    #: A campaign flies its missions inside it (docs/campaigns.md); ``flie-bt run`` keeps the mission's.
    geofence: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    @property
    def boxes(self) -> list[tuple[int, Box]]:
        """All blocks as (structure index, box)."""
        return [(i, b) for i, s in enumerate(self.structures) for b in s.boxes]

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point (N, 3) to the nearest structure."""
        return np.min([s.distance(points) for s in self.structures], axis=0)

    def ground_truth(self, spacing: float = 0.05) -> dict[str, dict[str, Any]]:
        """Per structure: volume (m³), exposed area (m²), bounds, and surface samples."""
        out = {}
        for s in self.structures:
            samples = s.surface_samples(spacing)
            lo, hi = s.bounds
            out[s.name] = {
                "volume": s.volume,
                "area": samples.total_area,
                "bounds": (lo.tolist(), hi.tolist()),
                "samples": samples,
            }
        return out


def _box_face_samples(box: Box, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell-centred samples on the six faces of ``box`` (world points, normals, areas)."""
    half = box.size / 2.0
    pts, nrm, area = [], [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        nu = max(1, math.ceil(box.size[u] / spacing - 1e-9))
        nv = max(1, math.ceil(box.size[v] / spacing - 1e-9))
        gu = (np.arange(nu) + 0.5) / nu * box.size[u] - half[u]
        gv = (np.arange(nv) + 0.5) / nv * box.size[v] - half[v]
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        cell = box.size[u] * box.size[v] / (nu * nv)
        for sign in (-1.0, 1.0):
            local = np.zeros((uu.size, 3))
            local[:, u] = uu.ravel()
            local[:, v] = vv.ravel()
            local[:, axis] = sign * half[axis]
            normal = np.zeros(3)
            normal[axis] = sign
            pts.append(box.center + local @ box.rotation.T)
            nrm.append(np.tile(box.rotation @ normal, (uu.size, 1)))
            area.append(np.full(uu.size, cell))
    return np.vstack(pts), np.vstack(nrm), np.concatenate(area)


def boxes_overlap(a: Box, b: Box, tol: float = _TOUCH) -> bool:
    """True when two boxes share volume (separating-axis test); boxes that only touch do not overlap."""
    ra, rb = a.rotation, b.rotation
    if abs(math.remainder(a.yaw - b.yaw, math.pi / 2)) < 1e-9:  # aligned axes: a's three suffice
        d = np.abs(ra.T @ (b.center - a.center))
        half_b = np.abs(ra.T @ rb) @ (b.size / 2)
        return bool(np.all(d < a.size / 2 + half_b - tol))
    axes = [ra[:, i] for i in range(3)] + [rb[:, i] for i in range(3)]
    for i in range(3):
        for j in range(3):
            c = np.cross(ra[:, i], rb[:, j])
            n = np.linalg.norm(c)
            if n > 1e-9:
                axes.append(c / n)
    ca_, cb_ = a.corners(), b.corners()
    for axis in axes:
        pa, pb = ca_ @ axis, cb_ @ axis
        if min(pa.max(), pb.max()) - max(pa.min(), pb.min()) <= tol:
            return False  # a separating (or touching) axis
    return True


# ----------------------------------------------------------------------------------------------------
# Loading


class _Checker:
    """Collects located errors while a world document is read."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.errors: list[MissionError] = []
        self.blocks = 0  # blocks so far, against MAX_BLOCKS

    def room_for(self, n: int, mark: Mark | None, path: str) -> bool:
        """Whether ``n`` more blocks fit under MAX_BLOCKS (an error once they do not)."""
        if self.blocks + n > MAX_BLOCKS:
            if self.blocks <= MAX_BLOCKS:
                self.error(
                    f"this adds {n} blocks to {self.blocks}: a world has at most {MAX_BLOCKS}",
                    mark,
                    path,
                    f"at most {MAX_BLOCKS} blocks (a typo in a length or a block size?)",
                )
            self.blocks = MAX_BLOCKS + 1
            return False
        self.blocks += n
        return True

    def error(self, message: str, mark: Mark | None, path: str, expected: str | None = None, **kw: Any):
        self.errors.append(MissionError(message, mark or Mark(self.file, 1, 1), path, expected, **kw))

    @staticmethod
    def key_mark(node: Any, key: Any) -> Mark | None:
        return node.key_marks.get(key) if isinstance(node, MarkedDict) else None

    @staticmethod
    def value_mark(node: Any, key: Any) -> Mark | None:
        if isinstance(node, MarkedDict):
            return node.value_marks.get(key)
        if isinstance(node, MarkedList) and isinstance(key, int) and key < len(node.item_marks):
            return node.item_marks[key]
        return None

    def mapping(self, node: Any, path: str, allowed: dict[str, bool], mark: Mark | None) -> bool:
        """Check ``node`` is a mapping with only ``allowed`` keys (value True: required)."""
        if not isinstance(node, dict):
            self.error(f"expected a mapping, got {_kind(node)}", mark, path, "a mapping of keys")
            return False
        for key in node:
            if key not in allowed:
                self.error(
                    f"unknown key '{key}'",
                    self.key_mark(node, key),
                    _join(path, str(key)),
                    "one of " + ", ".join(sorted(allowed)),
                    suggestion=suggest(str(key), allowed),
                )
        for key, required in allowed.items():
            if required and key not in node:
                self.error(f"missing required key '{key}'", getattr(node, "mark", mark), path)
        return True

    def number(
        self,
        node: Any,
        key: str,
        path: str,
        default: float | None = None,
        positive: bool = False,
        limits: tuple[float, float] | None = None,
    ) -> float | None:
        """``node[key]`` as a finite float (``default`` when absent, or after recording an error)."""
        if key not in node:
            return default
        value = _finite(node[key])
        mark = self.value_mark(node, key)
        if value is None:
            self.error(
                f"expected a finite number, got {_kind(node[key])}", mark, _join(path, key), "a number"
            )
            return default
        if positive and value <= 0:
            self.error(f"must be > 0, got {value:g}", mark, _join(path, key), "> 0")
            return default
        if limits is not None and not limits[0] <= value <= limits[1]:
            want = f"a number in [{limits[0]:g}, {limits[1]:g}]"
            self.error(f"{value:g} is out of range", mark, _join(path, key), want)
            return default
        return value

    def seed(self, node: Any, key: str, path: str, default: int) -> int:
        """A texture seed: a whole number in [0, MAX_SEED]."""
        if key not in node:
            return default
        value = node[key]
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
            self.error(
                f"expected a seed, got {_kind(value)}",
                self.value_mark(node, key),
                _join(path, key),
                f"a whole number in [0, {MAX_SEED}]",
            )
            return default
        return value

    def vector(
        self,
        node: Any,
        key: str,
        path: str,
        n: int | Sequence[int],
        default: Sequence[float] | None = None,
        positive: bool = False,
        limits: tuple[float, float] = (-MAX_COORDINATE, MAX_COORDINATE),
    ) -> np.ndarray | None:
        """``node[key]`` as a vector of ``n`` finite numbers within ``limits`` (None after an error)."""
        if key not in node:
            return None if default is None else np.asarray(default, dtype=float)
        value = node[key]
        sizes = (n,) if isinstance(n, int) else tuple(n)
        mark = self.value_mark(node, key)
        want = " or ".join(f"a list of {s} numbers" for s in sizes)
        if not isinstance(value, list) or len(value) not in sizes:
            self.error(f"expected {want}, got {_kind(value)}", mark, _join(path, key), want)
            return None
        numbers = [_finite(v) for v in value]
        for i, (v, num) in enumerate(zip(value, numbers, strict=True)):
            if num is None:
                self.error(
                    f"entry {i} is not a finite number: {_kind(v)}",
                    self.value_mark(value, i) or mark,
                    f"{_join(path, key)}[{i}]",
                    want,
                )
                return None
        arr = np.asarray(numbers, dtype=float)
        if positive and np.any(arr <= 0):
            self.error(f"every entry must be > 0, got {value}", mark, _join(path, key), "positive sizes")
            return None
        if np.any(arr < limits[0]) or np.any(arr > limits[1]):
            self.error(
                f"{arr.tolist()} is out of range",
                mark,
                _join(path, key),
                f"numbers in [{limits[0]:g}, {limits[1]:g}] m",
            )
            return None
        return arr

    def string(self, node: Any, key: str, path: str, default: str, choices: Sequence[str] | None = None):
        if key not in node:
            return default
        value = node[key]
        mark = self.value_mark(node, key)
        if not isinstance(value, str):
            self.error(f"expected a string, got {_kind(value)}", mark, _join(path, key))
            return default
        if choices is not None and value not in choices:
            self.error(
                f"'{value}' is not valid",
                mark,
                _join(path, key),
                "one of " + ", ".join(choices),
                suggestion=suggest(value, choices),
            )
            return default
        return value

    def list_of(self, node: Any, key: str, path: str) -> list[tuple[int, Any, str, Mark | None]]:
        if key not in node:
            return []
        value = node[key]
        if not isinstance(value, list):
            self.error(f"expected a list, got {_kind(value)}", self.value_mark(node, key), _join(path, key))
            return []
        return [
            (i, item, f"{_join(path, key)}[{i}]", self.value_mark(value, i)) for i, item in enumerate(value)
        ]


def _finite(value: Any) -> float | None:
    """A finite float from an int or float (not a bool), or None (10**400 overflows: None)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"a number ({value})"
    if isinstance(value, str):
        return f"a string ('{value}')"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


_TOP_KEYS = {
    "name": False,
    "seed": False,
    "start": True,
    "ground": False,
    "geofence": False,
    "generator": False,
    "structures": True,
}
_GEOFENCE_KEYS = {"min": True, "max": True}
_START_KEYS = {"position": True, "yaw_deg": False}
_GROUND_KEYS = {"size": False, "texture": False}
_STRUCTURE_KEYS = {
    "name": True,
    "seed": False,
    "texture": False,
    "blocks": False,
    "walls": False,
    "towers": False,
}
_LOOK = {"texture": False, "color": False}
_BLOCK_KEYS = {"center": True, "size": False, "yaw_deg": False, **_LOOK}
_WALL_KEYS = {
    "origin": True,
    "yaw_deg": False,
    "length": True,
    "height": True,
    "block": False,
    "missing": False,
    **_LOOK,
}
_TOWER_KEYS = {
    "center": True,
    "footprint": False,
    "height": True,
    "block_height": False,
    "yaw_deg": False,
    **_LOOK,
}
_TEXTURES = ("pattern", "plain")
_SIZES = (MIN_SIZE, MAX_SIZE)
_LENGTHS = (MIN_SIZE, 2 * MAX_COORDINATE)
_YAWS = (-3600.0, 3600.0)  # degrees


def _look(c: _Checker, node: Any, path: str, default_texture: str) -> tuple[str, tuple | None]:
    texture = c.string(node, "texture", path, default_texture, _TEXTURES)
    color = c.vector(node, "color", path, 3, limits=(0.0, 1.0))
    return texture, (None if color is None else tuple(float(x) for x in color))


def _count(c: _Checker, node: Any, key: str, path: str, total: float, unit: float) -> int | None:
    n = total / unit
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        near = max(1, round(n)) * unit
        c.error(
            f"{total:g} m is not a whole number of {unit:g} m blocks",
            c.value_mark(node, key),
            _join(path, key),
            f"a multiple of {unit:g} m (e.g. {near:g})",
        )
        return None
    return round(n)


def _parse_blocks(c: _Checker, node: Any, path: str, texture: str) -> list[tuple[Box, str, Mark | None]]:
    boxes = []
    for _i, item, p, mark in c.list_of(node, "blocks", path):
        if not c.mapping(item, p, _BLOCK_KEYS, mark):
            continue
        center = c.vector(item, "center", p, 3)
        size = c.vector(item, "size", p, 3, default=DEFAULT_BLOCK, positive=True, limits=_SIZES)
        yaw = math.radians(c.number(item, "yaw_deg", p, 0.0, limits=_YAWS))
        tex, color = _look(c, item, p, texture)
        if center is not None and size is not None and c.room_for(1, mark, p):
            boxes.append((Box(center, size, yaw, tex, color), p, mark))
    return boxes


def _parse_walls(c: _Checker, node: Any, path: str, texture: str) -> list[tuple[Box, str, Mark | None]]:
    boxes = []
    for _i, item, p, mark in c.list_of(node, "walls", path):
        if not c.mapping(item, p, _WALL_KEYS, mark):
            continue
        origin = c.vector(item, "origin", p, (2, 3))
        yaw = math.radians(c.number(item, "yaw_deg", p, 0.0, limits=_YAWS))
        block = c.vector(item, "block", p, 3, default=DEFAULT_BLOCK, positive=True, limits=_SIZES)
        length = c.number(item, "length", p, positive=True, limits=_LENGTHS)
        height = c.number(item, "height", p, positive=True, limits=_LENGTHS)
        tex, color = _look(c, item, p, texture)
        if origin is None or block is None or length is None or height is None:
            continue
        cols = _count(c, item, "length", p, length, block[0])
        rows = _count(c, item, "height", p, height, block[2])
        if cols is None or rows is None or not c.room_for(cols * rows, mark, p):
            continue
        missing = set()
        for _j, cell, mp, mmark in c.list_of(item, "missing", p):
            ok = isinstance(cell, list) and len(cell) == 2 and all(type(v) is int for v in cell)
            if not ok or not (0 <= cell[0] < cols and 0 <= cell[1] < rows):
                c.error(
                    f"expected [column, row] with column in 0..{cols - 1} and row in 0..{rows - 1}, "
                    f"got {cell!r}",
                    mmark,
                    mp,
                    "[column, row] of a block (0-based; columns from the origin, rows from the bottom)",
                )
                continue
            missing.add((cell[0], cell[1]))
        base = np.array([origin[0], origin[1], origin[2] if len(origin) == 3 else 0.0])
        along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        for col in range(cols):
            for row in range(rows):
                if (col, row) in missing:
                    continue
                center = base + along * (col + 0.5) * block[0] + np.array([0.0, 0.0, (row + 0.5) * block[2]])
                boxes.append((Box(center, block.copy(), yaw, tex, color), p, mark))
    return boxes


def _parse_towers(c: _Checker, node: Any, path: str, texture: str) -> list[tuple[Box, str, Mark | None]]:
    boxes = []
    for _i, item, p, mark in c.list_of(node, "towers", path):
        if not c.mapping(item, p, _TOWER_KEYS, mark):
            continue
        center = c.vector(item, "center", p, (2, 3))
        footprint = c.vector(item, "footprint", p, 2, default=(0.6, 0.6), positive=True, limits=_SIZES)
        height = c.number(item, "height", p, positive=True, limits=_LENGTHS)
        block_h = c.number(item, "block_height", p, DEFAULT_BLOCK[2], positive=True, limits=_SIZES)
        yaw = math.radians(c.number(item, "yaw_deg", p, 0.0, limits=_YAWS))
        tex, color = _look(c, item, p, texture)
        if center is None or footprint is None or height is None or block_h is None:
            continue
        rows = _count(c, item, "height", p, height, block_h)
        if rows is None or not c.room_for(rows, mark, p):
            continue
        z0 = center[2] if len(center) == 3 else 0.0
        for row in range(rows):
            ctr = np.array([center[0], center[1], z0 + (row + 0.5) * block_h])
            boxes.append(
                (Box(ctr, np.array([footprint[0], footprint[1], block_h]), yaw, tex, color), p, mark)
            )
    return boxes


def parse_world(data: Any, file: str = "<string>") -> World:
    """Build a :class:`World` from a parsed (marked) YAML document; raises :class:`MissionErrors`."""
    c = _Checker(file)
    root_mark = getattr(data, "mark", Mark(file, 1, 1))
    if not c.mapping(data, "", _TOP_KEYS, root_mark):
        raise MissionErrors(c.errors)
    name = c.string(data, "name", "", Path(file).stem)
    seed = c.seed(data, "seed", "", 0)

    start = StartPose(np.zeros(3), 0.0)
    if "start" in data and c.mapping(data["start"], "start", _START_KEYS, c.value_mark(data, "start")):
        pos = c.vector(data["start"], "position", "start", (2, 3))
        yaw = math.radians(c.number(data["start"], "yaw_deg", "start", 0.0, limits=_YAWS))
        if pos is not None:
            start = StartPose(np.array([pos[0], pos[1], pos[2] if len(pos) == 3 else 0.0]), yaw)

    ground_size, ground_texture = (30.0, 30.0), True
    if "ground" in data and c.mapping(data["ground"], "ground", _GROUND_KEYS, c.value_mark(data, "ground")):
        size = c.vector(
            data["ground"], "size", "ground", 2, default=ground_size, positive=True, limits=(1.0, MAX_GROUND)
        )
        ground_size = tuple(size) if size is not None else ground_size
        tex = data["ground"].get("texture", True)
        if not isinstance(tex, bool):
            c.error(
                f"expected true or false, got {_kind(tex)}",
                c.value_mark(data["ground"], "texture"),
                "ground.texture",
            )
        else:
            ground_texture = tex

    geofence = _parse_geofence(c, data, start)
    metadata: dict[str, Any] = {}
    if "generator" in data:  # how the world was made (flie_bt.worldgen): kept, not interpreted
        if isinstance(data["generator"], dict):
            metadata["generator"] = _plain(data["generator"])
        else:
            c.error(
                f"expected a mapping, got {_kind(data['generator'])}",
                c.value_mark(data, "generator"),
                "generator",
                "a mapping (written by `flie-bt world generate`)",
            )

    structures: list[Structure] = []
    located: list[tuple[str, Box, str, Mark | None]] = []
    if "structures" in data:
        items = c.list_of(data, "structures", "")
        if not items and isinstance(data["structures"], list):
            c.error("a world needs at least one structure", c.value_mark(data, "structures"), "structures")
        names: dict[str, str] = {}
        for i, item, p, mark in items:
            if not c.mapping(item, p, _STRUCTURE_KEYS, mark):
                continue
            sname = c.string(item, "name", p, f"structure_{i}")
            if sname in names:
                c.error(
                    f"duplicate structure name '{sname}' (also {names[sname]})", c.value_mark(item, "name"), p
                )
            names[sname] = p
            sseed = c.seed(item, "seed", p, (seed * 1000 + i) % (MAX_SEED + 1))
            texture = c.string(item, "texture", p, "pattern", _TEXTURES)
            found = _parse_blocks(c, item, p, texture) + _parse_walls(c, item, p, texture)
            found += _parse_towers(c, item, p, texture)
            if not found and not any(k in item for k in ("blocks", "walls", "towers")):
                c.error("a structure needs blocks, walls or towers", mark, p)
            located += [(sname, b, bp, bm) for b, bp, bm in found]
            if found:
                structures.append(Structure(sname, tuple(b for b, _, _ in found), sseed))

    # Blocks may touch but not overlap: overlapping blocks would make the ground-truth volume wrong.
    # A vectorised distance test leaves the exact (separating-axis) test to the pairs that are near.
    if located:
        centers = np.array([box.center for _, box, _, _ in located])
        radii = np.array([np.linalg.norm(box.size) / 2 for _, box, _, _ in located])
        overlaps = 0
        for a in range(len(located) - 1):
            gap = np.linalg.norm(centers[a + 1 :] - centers[a], axis=1) - radii[a + 1 :] - radii[a]
            for b in np.flatnonzero(gap < 0) + a + 1:
                _sa, ba, pa, _ = located[a]
                _sb, bb, pb, mb = located[b]
                if not boxes_overlap(ba, bb):
                    continue
                overlaps += 1
                if overlaps <= MAX_OVERLAP_ERRORS:
                    c.error(
                        f"a block at {np.round(bb.center, 3).tolist()} overlaps a block of {pa} "
                        f"at {np.round(ba.center, 3).tolist()}",
                        mb,
                        pb,
                        "blocks that touch at most",
                    )
        if overlaps > MAX_OVERLAP_ERRORS:
            _, _, p0, m0 = located[0]
            c.error(
                f"{overlaps - MAX_OVERLAP_ERRORS} more overlapping pairs of blocks not listed",
                m0,
                p0,
                "blocks that touch at most",
            )
    for _, box, p, mark in located:
        if box.corners()[:, 2].min() < -1e-6:
            c.error("a block reaches below the ground (z < 0)", mark, p, "blocks at z >= 0")
    if c.errors:
        raise MissionErrors(c.errors)
    return World(name, tuple(structures), start, ground_size, ground_texture, seed, file, metadata, geofence)


def _parse_geofence(c: _Checker, data: Any, start: StartPose) -> Any:
    """The optional ``geofence: {min: [x, y, z], max: [x, y, z]}``: min below max, the start inside."""
    if "geofence" not in data:
        return None
    node, mark = data["geofence"], c.value_mark(data, "geofence")
    if not c.mapping(node, "geofence", _GEOFENCE_KEYS, mark):
        return None
    lower = c.vector(node, "min", "geofence", 3)
    upper = c.vector(node, "max", "geofence", 3)
    if lower is None or upper is None:
        return None
    if not np.all(lower < upper):
        c.error(
            f"min {lower.tolist()} is not below max {upper.tolist()} on every axis",
            mark,
            "geofence",
            "min < max on x, y and z",
        )
        return None
    if not (np.all(start.position >= lower) and np.all(start.position <= upper)):
        c.error(
            f"the start {start.position.tolist()} is outside the geofence",
            mark,
            "geofence",
            "a fence that contains the start",
        )
        return None
    return tuple(float(v) for v in lower), tuple(float(v) for v in upper)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def load_world(path: str | Path, display_name: str | None = None) -> World:
    """Read a world YAML file; raises :class:`MissionErrors` naming file, line and key of every problem.

    ``display_name`` is how errors name the file (defaults to ``path``)."""
    name = display_name if display_name is not None else str(path)
    data, problems = load_yaml(path, name)
    if problems:
        raise MissionErrors(problems)
    return parse_world(data, name)


def world_from_text(text: str, file: str = "<string>") -> World:
    """Parse a world from YAML text (tests, generated worlds)."""
    data, problems = load_yaml_text(text, file)
    if problems:
        raise MissionErrors(problems)
    return parse_world(data, file)
