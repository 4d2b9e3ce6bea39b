"""World files: structures of EverBlock-like modular blocks, a ground plane and the MAV's start pose.

A world is data a user writes (YAML, see ``docs/worlds.md``). Structures are lists of boxes, written one
by one (``blocks``) or with compact primitives (``walls`` of blocks with missing ones, ``towers``). The
loader expands the primitives into boxes and computes each structure's ground truth for the metrics:
its volume (exact: blocks may touch but not overlap, which the loader checks) and samples of its exposed
surface. Each mapping of the file is checked by :mod:`flie_bt.config.fields`, the code that checks a
mission's sections, so bad files get the mission loader's errors (file, line, column, key path, what
was expected, nearest valid key).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.boxes import box_signed_distances
from flie_bt.config.errors import FileErrors, Mark, MissionErrors
from flie_bt.config.fields import Field, check_fields, item_mark, value_mark
from flie_bt.config.marked_yaml import load_yaml, load_yaml_text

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
# Loading: each mapping of the file is checked against its fields by flie_bt.config.fields, as a
# mission's sections are; what no single key can say (whole numbers of blocks, overlaps, the fence
# around the start) is checked here.

TEXTURES = ("pattern", "plain")
_POSITION = {"unit": "m", "minimum": -MAX_COORDINATE, "maximum": MAX_COORDINATE}
_SIZE = {"unit": "m", "minimum": MIN_SIZE, "maximum": MAX_SIZE}
_LENGTH = {"unit": "m", "minimum": MIN_SIZE, "maximum": 2 * MAX_COORDINATE}
_SEED = {"minimum": 0, "maximum": MAX_SEED}
_YAW = Field("yaw_deg", float, 0.0, "deg", -3600.0, 3600.0, doc="yaw about +z")
_LOOK = (
    Field("texture", str, None, choices=TEXTURES, doc="default: the structure's"),
    Field("color", list, None, minimum=0.0, maximum=1.0, length=3, doc="base colour; default: from the seed"),
)
TOP_FIELDS = (
    Field("name", str, None, doc="default: the file's name"),
    Field("seed", int, 0, **_SEED, doc="texture seed"),
    Field("start", dict, doc="where the MAV sits before take-off"),
    Field("ground", dict, None),
    Field("geofence", dict, None, doc="the box a campaign flies this world's missions in"),
    Field("generator", dict, None, doc="how the world was made (flie-bt world generate): kept as written"),
    Field("structures", list),
)
START_FIELDS = (Field("position", list, length=(2, 3), **_POSITION), _YAW)
GROUND_FIELDS = (
    Field("size", list, (30.0, 30.0), "m", 1.0, MAX_GROUND, length=2),
    Field("texture", bool, True),
)
GEOFENCE_FIELDS = (Field("min", list, length=3, **_POSITION), Field("max", list, length=3, **_POSITION))
STRUCTURE_FIELDS = (
    Field("name", str),
    Field("seed", int, None, **_SEED, doc="default: from the world's seed"),
    Field("texture", str, "pattern", choices=TEXTURES),
    Field("blocks", list, None),
    Field("walls", list, None),
    Field("towers", list, None),
)
BLOCK_FIELDS = (
    Field("center", list, length=3, **_POSITION),
    Field("size", list, DEFAULT_BLOCK, length=3, **_SIZE),
    _YAW,
    *_LOOK,
)
WALL_FIELDS = (
    Field("origin", list, length=(2, 3), **_POSITION),
    _YAW,
    Field("length", float, **_LENGTH),
    Field("height", float, **_LENGTH),
    Field("block", list, DEFAULT_BLOCK, length=3, **_SIZE),
    Field("missing", list, None, doc="[column, row] of each block left out"),
    *_LOOK,
)
TOWER_FIELDS = (
    Field("center", list, length=(2, 3), **_POSITION),
    Field("footprint", list, (0.6, 0.6), length=2, **_SIZE),
    Field("height", float, **_LENGTH),
    Field("block_height", float, DEFAULT_BLOCK[2], **_SIZE),
    _YAW,
    *_LOOK,
)

#: A located box: the box, the key path and the mark of the entry that made it.
_Located = tuple[Box, str, Mark]


class _Reading(FileErrors):
    """The errors found so far in one world document, and its blocks against MAX_BLOCKS."""

    def __init__(self, file: str) -> None:
        super().__init__(file)
        self.blocks = 0

    def section(self, node: Any, fields: tuple[Field, ...], path: str, mark: Mark) -> dict[str, Any] | None:
        """Every field's value: as checked, else the default (None for a required key), so that the checks
        after it still run and report at once; None when ``node`` is not a mapping."""
        values = check_fields(node, fields, path, getattr(node, "mark", mark), self.errors)
        if not isinstance(node, Mapping):
            return None
        return {f.name: values.get(f.name, None if f.required else f.default) for f in fields}

    def items(self, node: Any, values: dict[str, Any], key: str, path: str) -> list[tuple[Any, str, Mark]]:
        """The entries of list ``key`` (checked to be a list) with their key paths and marks."""
        if values[key] is None:
            return []
        raw, base = node[key], f"{path}.{key}" if path else key
        fallback = value_mark(node, key, self.top) or self.top
        return [(item, f"{base}[{i}]", item_mark(raw, i, fallback) or fallback) for i, item in enumerate(raw)]

    def room_for(self, n: int, mark: Mark, path: str) -> bool:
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

    def count(self, node: Any, key: str, path: str, total: float, unit: float) -> int | None:
        """How many ``unit``-sized blocks make ``total`` (an error unless a whole number)."""
        n = total / unit
        if abs(n - round(n)) <= 1e-6 and round(n) >= 1:
            return round(n)
        near = max(1, round(n)) * unit
        self.error(
            f"{total:g} m is not a whole number of {unit:g} m blocks",
            value_mark(node, key, self.top),
            f"{path}.{key}",
            f"a multiple of {unit:g} m (e.g. {near:g})",
        )
        return None


def _xyz(v: Sequence[float]) -> np.ndarray:
    """An xy or xyz position as xyz (z = 0 on the ground)."""
    return np.array([v[0], v[1], v[2] if len(v) == 3 else 0.0])


def _look(v: dict[str, Any], texture: str) -> tuple[str, tuple[float, float, float] | None]:
    color = v["color"]
    return v["texture"] or texture, (None if color is None else (color[0], color[1], color[2]))


def _parse_blocks(r: _Reading, node: Any, values: dict, path: str, texture: str) -> list[_Located]:
    boxes = []
    for item, p, mark in r.items(node, values, "blocks", path):
        v = r.section(item, BLOCK_FIELDS, p, mark)
        if v is None or v["center"] is None or not r.room_for(1, mark, p):
            continue
        tex, color = _look(v, texture)
        box = Box(np.array(v["center"]), np.array(v["size"]), math.radians(v["yaw_deg"]), tex, color)
        boxes.append((box, p, mark))
    return boxes


def _missing_cells(r: _Reading, item: Any, v: dict, p: str, cols: int, rows: int) -> set[tuple[int, int]]:
    missing = set()
    for cell, mp, mmark in r.items(item, v, "missing", p):
        ok = isinstance(cell, list) and len(cell) == 2 and all(type(c) is int for c in cell)
        if not ok or not (0 <= cell[0] < cols and 0 <= cell[1] < rows):
            r.error(
                f"expected [column, row] with column in 0..{cols - 1} and row in 0..{rows - 1}, got {cell!r}",
                mmark,
                mp,
                "[column, row] of a block (0-based; columns from the origin, rows from the bottom)",
            )
            continue
        missing.add((cell[0], cell[1]))
    return missing


def _parse_walls(r: _Reading, node: Any, values: dict, path: str, texture: str) -> list[_Located]:
    boxes = []
    for item, p, mark in r.items(node, values, "walls", path):
        v = r.section(item, WALL_FIELDS, p, mark)
        if v is None or v["origin"] is None or v["length"] is None or v["height"] is None:
            continue
        block = np.array(v["block"])
        cols = r.count(item, "length", p, v["length"], block[0])
        rows = r.count(item, "height", p, v["height"], block[2])
        if cols is None or rows is None or not r.room_for(cols * rows, mark, p):
            continue
        missing = _missing_cells(r, item, v, p, cols, rows)
        tex, color = _look(v, texture)
        yaw = math.radians(v["yaw_deg"])
        base, along = _xyz(v["origin"]), np.array([math.cos(yaw), math.sin(yaw), 0.0])
        for col in range(cols):
            for row in range(rows):
                if (col, row) in missing:
                    continue
                center = base + along * (col + 0.5) * block[0] + np.array([0.0, 0.0, (row + 0.5) * block[2]])
                boxes.append((Box(center, block.copy(), yaw, tex, color), p, mark))
    return boxes


def _parse_towers(r: _Reading, node: Any, values: dict, path: str, texture: str) -> list[_Located]:
    boxes = []
    for item, p, mark in r.items(node, values, "towers", path):
        v = r.section(item, TOWER_FIELDS, p, mark)
        if v is None or v["center"] is None or v["height"] is None:
            continue
        block_h = v["block_height"]
        rows = r.count(item, "height", p, v["height"], block_h)
        if rows is None or not r.room_for(rows, mark, p):
            continue
        tex, color = _look(v, texture)
        center, size = _xyz(v["center"]), np.array([*v["footprint"], block_h])
        for row in range(rows):
            ctr = center + np.array([0.0, 0.0, (row + 0.5) * block_h])
            boxes.append((Box(ctr, size.copy(), math.radians(v["yaw_deg"]), tex, color), p, mark))
    return boxes


def _parse_structures(r: _Reading, data: Any, top: dict, seed: int) -> tuple[list[Structure], list]:
    """The structures and every box with its structure's name, key path and mark."""
    structures: list[Structure] = []
    located: list[tuple[str, Box, str, Mark]] = []
    items = r.items(data, top, "structures", "")
    if top["structures"] == []:
        r.error("a world needs at least one structure", value_mark(data, "structures", r.top), "structures")
    names: dict[str, str] = {}
    for i, (item, p, mark) in enumerate(items):
        v = r.section(item, STRUCTURE_FIELDS, p, mark)
        if v is None:
            continue
        name = v["name"] if v["name"] is not None else f"structure_{i}"
        if name in names:
            r.error(
                f"duplicate structure name '{name}' (also {names[name]})", value_mark(item, "name", mark), p
            )
        names[name] = p
        sseed = v["seed"] if v["seed"] is not None else (seed * 1000 + i) % (MAX_SEED + 1)
        found = _parse_blocks(r, item, v, p, v["texture"]) + _parse_walls(r, item, v, p, v["texture"])
        found += _parse_towers(r, item, v, p, v["texture"])
        if not found and not any(k in item for k in ("blocks", "walls", "towers")):
            r.error("a structure needs blocks, walls or towers", mark, p)
        located += [(name, b, bp, bm) for b, bp, bm in found]
        if found:
            structures.append(Structure(name, tuple(b for b, _, _ in found), sseed))
    return structures, located


def _check_overlaps(r: _Reading, located: list[tuple[str, Box, str, Mark]]) -> None:
    """Blocks may touch but not overlap: overlapping blocks would make the ground-truth volume wrong.
    A vectorised distance test leaves the exact (separating-axis) test to the pairs that are near."""
    if not located:
        return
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
                r.error(
                    f"a block at {np.round(bb.center, 3).tolist()} overlaps a block of {pa} "
                    f"at {np.round(ba.center, 3).tolist()}",
                    mb,
                    pb,
                    "blocks that touch at most",
                )
    if overlaps > MAX_OVERLAP_ERRORS:
        _, _, p0, m0 = located[0]
        r.error(
            f"{overlaps - MAX_OVERLAP_ERRORS} more overlapping pairs of blocks not listed",
            m0,
            p0,
            "blocks that touch at most",
        )


def parse_world(data: Any, file: str = "<string>") -> World:
    """Build a :class:`World` from a parsed (marked) YAML document; raises :class:`MissionErrors`."""
    r = _Reading(file)
    top = r.section(data, TOP_FIELDS, "", r.top)
    if top is None:
        raise MissionErrors(r.errors)
    start = StartPose(np.zeros(3), 0.0)
    if top["start"] is not None:
        v = r.section(data["start"], START_FIELDS, "start", value_mark(data, "start", r.top))
        if v is not None and v["position"] is not None:
            start = StartPose(_xyz(v["position"]), math.radians(v["yaw_deg"]))
    ground_size, ground_texture = (30.0, 30.0), True
    if top["ground"] is not None:
        v = r.section(data["ground"], GROUND_FIELDS, "ground", value_mark(data, "ground", r.top))
        if v is not None:
            ground_size, ground_texture = tuple(v["size"]), v["texture"]
    geofence = _parse_geofence(r, data, top, start)
    metadata = {} if top["generator"] is None else {"generator": top["generator"]}
    structures, located = _parse_structures(r, data, top, top["seed"])
    _check_overlaps(r, located)
    for _, box, p, mark in located:
        if box.corners()[:, 2].min() < -1e-6:
            r.error("a block reaches below the ground (z < 0)", mark, p, "blocks at z >= 0")
    if r.errors:
        raise MissionErrors(r.errors)
    name = top["name"] if top["name"] is not None else Path(file).stem
    return World(
        name, tuple(structures), start, ground_size, ground_texture, top["seed"], file, metadata, geofence
    )


def _parse_geofence(r: _Reading, data: Any, top: dict, start: StartPose) -> Any:
    """The optional ``geofence: {min: [x, y, z], max: [x, y, z]}``: min below max, the start inside."""
    if top["geofence"] is None:
        return None
    mark = value_mark(data, "geofence", r.top)
    v = r.section(data["geofence"], GEOFENCE_FIELDS, "geofence", mark)
    if v is None or v["min"] is None or v["max"] is None:
        return None
    lower, upper = np.array(v["min"]), np.array(v["max"])
    if not np.all(lower < upper):
        r.error(
            f"min {lower.tolist()} is not below max {upper.tolist()} on every axis",
            mark,
            "geofence",
            "min < max on x, y and z",
        )
        return None
    if not (np.all(start.position >= lower) and np.all(start.position <= upper)):
        r.error(
            f"the start {start.position.tolist()} is outside the geofence",
            mark,
            "geofence",
            "a fence that contains the start",
        )
        return None
    return tuple(float(x) for x in lower), tuple(float(x) for x in upper)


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
