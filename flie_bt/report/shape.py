"""The 3-D alpha shape of a merged depth cloud, with its enclosed interior filled, and its volume.

Why the filling: a depth camera samples only surfaces, so the alpha complex of the cloud (the Delaunay
tetrahedra whose circumradius is below ``alpha``) is a thin shell around the structure and its volume is
close to zero. The paper reports the volume of the *solid* (2.13 m³, MATLAB ``alphaShape``), so the
tetrahedra the shell encloses are added. Two ways of deciding "enclosed" are offered:

- ``fill="flood"`` — topological: a tetrahedron that is not in the alpha complex is *exterior* when it can
  be reached from the convex hull's boundary through other non-complex tetrahedra; the rest is enclosed.
  Exact for a closed scan, but a drone with a level camera never sees a structure's top, and through an
  open top the flood reaches the whole inside: the result is the hollow shell again.
- ``fill="hybrid"`` (default) — the flood's result united with a voxel test: the cloud is voxelised
  (``voxel``), closed morphologically with a ball of radius ``alpha`` (the alpha ball cannot pass a gap
  narrower than 2·alpha, so neither may the fill), and filled both in 3-D and **slice by slice in z**.
  A horizontal slice through the side walls of a block is a ring even when the top and bottom were
  never seen. The ring is often *not closed*: a strip of wall or a concave corner the camera never saw
  leaves a gap wider than the closing can bridge (2·alpha), and filling the slice's holes then fills
  nothing at those heights (the mock-up read −29 %). So a slice's cell counts as inside when most rays
  cast from it in the slice hit a wall (:func:`enclosed_in_slices`, 14 of 16): a gap lets only the rays
  aimed through it escape. A tetrahedron whose centroid (and the points halfway to its vertices) fall
  in the filled voxels — less the closing's outward skin, which is not solid (:func:`filled_grid`) —
  is enclosed. The volume is then the sum of tetrahedron volumes (no half-voxel
  bias: the surface passes through the measured points), and the boundary mesh is the set of faces
  between solid and exterior.
  The open top is therefore capped at the highest seen level, flat (by the top ring's own outline, not
  its convex hull, so L-shaped or concave footprints keep their shape).
- ``fill="voxel"`` — the filled voxel grid itself (count × voxel³); kept for comparison, biased high by
  about half a voxel of thickness over the whole surface.

``ground_z``: the filter masks everything below 0.2 m, so the lowest 0.2 m of a structure standing on the
ground is never in the cloud. When ``ground_z`` is given, each cloud column whose lowest point lies
within ``ground_reach`` of the ground is extended down to ``ground_z`` before the shape is built (a
structure stands on the ground; without this its volume misses the masked band). Default None: the shape
of the cloud as recorded, as the paper computes it.

Defaults suit a cloud voxelised at ~0.05 m from a camera at ~1 m standoff: ``alpha = 0.12`` m bridges
holes up to 0.24 m in a wall (missed strips between views) and keeps a 0.3 m gap between two structures
open (the paper's mock-up has a pillar 0.3 m off its far face); noise is handled by
:func:`denoise_cloud`. Measured figures are in ``docs/report.md``.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.spatial import Delaunay, QhullError

from flie_bt.report.ply import write_ply

FILL_METHODS = ("hybrid", "flood", "voxel")
SLICE_DIRECTIONS = 16  # rays per cell in the slice test (enclosed_in_slices)
SLICE_ENCLOSURE = 0.875  # fraction of them that must hit a wall: 14 of 16
_STL_RECORD = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


@dataclass(frozen=True)
class ShapeParams:
    """Alpha-shape settings (metres). See the module docstring for what each does and why."""

    alpha: float = 0.12
    voxel: float = 0.05
    fill: str = "hybrid"
    ground_z: float | None = None
    ground_reach: float = 0.4
    downsample: bool = True
    denoise: bool = True
    denoise_radius: float | None = None  # None: 2 * voxel


@dataclass
class AlphaShape:
    """An alpha shape: boundary mesh (outward-oriented triangles), volume (m³) and bookkeeping counts."""

    vertices: np.ndarray  # (V,3)
    faces: np.ndarray  # (F,3) int, counter-clockwise seen from outside
    volume: float  # of the (denoised) boundary mesh: what is reported
    volume_tetra: float  # sum of the solid tetrahedra (the surface through the outermost noisy points)
    n_points: int  # points the shape was built from (after downsampling / ground extension)
    n_tetra: int  # Delaunay tetrahedra
    n_complex: int  # tetrahedra in the alpha complex
    n_enclosed: int  # tetrahedra added as enclosed interior
    params: ShapeParams

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


def voxel_downsample(points: np.ndarray, leaf: float) -> np.ndarray:
    """One point per occupied voxel (the centroid), in a deterministic (sorted voxel) order."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0 or leaf <= 0:
        return pts
    keys = np.floor(pts / leaf).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse, pts)
    return sums / counts[:, None]


def extend_to_ground(points: np.ndarray, ground_z: float, voxel: float, reach: float) -> np.ndarray:
    """Add points below each xy column's lowest point, down to ``ground_z``, every ``voxel`` metres.

    Only columns whose lowest point is within ``reach`` of the ground are extended: those are the walls
    cut off by the filter's ground mask.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return pts
    cols = np.floor(pts[:, :2] / voxel).astype(np.int64)
    order = np.lexsort((pts[:, 2], cols[:, 1], cols[:, 0]))
    cs = cols[order]
    first = np.ones(len(cs), dtype=bool)
    first[1:] = np.any(cs[1:] != cs[:-1], axis=1)
    lowest = pts[order][first]
    lowest = lowest[(lowest[:, 2] > ground_z) & (lowest[:, 2] <= ground_z + reach)]
    extra = []
    for p in lowest:
        zs = np.arange(ground_z, p[2] - 0.5 * voxel, voxel)
        if len(zs):
            extra.append(np.column_stack([np.full(len(zs), p[0]), np.full(len(zs), p[1]), zs]))
    if not extra:
        return pts
    return np.vstack([pts, *extra])


def _tetra_geometry(pts: np.ndarray, simplices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = pts[simplices[:, 0]]
    u = pts[simplices[:, 1]] - a
    v = pts[simplices[:, 2]] - a
    w = pts[simplices[:, 3]] - a
    vxw = np.cross(v, w)
    det = np.einsum("ij,ij->i", u, vxw)
    num = (
        np.einsum("ij,ij->i", u, u)[:, None] * vxw
        + np.einsum("ij,ij->i", v, v)[:, None] * np.cross(w, u)
        + np.einsum("ij,ij->i", w, w)[:, None] * np.cross(u, v)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.linalg.norm(num, axis=1) / np.abs(2.0 * det)
    radius[~np.isfinite(radius)] = np.inf
    volume = np.abs(det) / 6.0
    centroid = a + (u + v + w) / 4.0
    return radius, volume, centroid


def _face_radius(pts: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    """(T,4) circumradius of the triangle opposite each vertex of each tetrahedron."""
    out = np.empty((len(simplices), 4))
    for j in range(4):
        a, b, c = (pts[simplices[:, k]] for k in range(4) if k != j)
        ab, ac, bc = (
            np.linalg.norm(b - a, axis=1),
            np.linalg.norm(c - a, axis=1),
            np.linalg.norm(c - b, axis=1),
        )
        area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = ab * ac * bc / (2.0 * area2)
        r[~np.isfinite(r)] = np.inf
        out[:, j] = r
    return out


def _flood_exterior(neighbors: np.ndarray, inside: np.ndarray, open_face: np.ndarray) -> np.ndarray:
    """Tetrahedra not in ``inside`` reachable from outside the hull through other such tetrahedra.

    The flood crosses only ``open_face`` faces: a triangle of the alpha complex (circumradius < alpha)
    is a wall even when neither tetrahedron on its sides is in the complex — a noisy flat wall is
    mostly slivers with huge circumradii, and without this the flood leaks through every wall.
    """
    exterior = np.zeros(len(neighbors), dtype=bool)
    seeds = np.flatnonzero(~inside & np.any((neighbors < 0) & open_face, axis=1))
    exterior[seeds] = True
    frontier = seeds
    while len(frontier):
        nb = np.where(open_face[frontier], neighbors[frontier], -1).reshape(-1)
        nb = nb[nb >= 0]
        nb = np.unique(nb[~inside[nb] & ~exterior[nb]])
        exterior[nb] = True
        frontier = nb
    return exterior


@dataclass
class _Grid:
    origin: np.ndarray
    voxel: float
    filled: np.ndarray  # bool 3-D

    def lookup(self, xyz: np.ndarray) -> np.ndarray:
        idx = np.floor((xyz - self.origin) / self.voxel).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.array(self.filled.shape)), axis=1)
        out = np.zeros(len(xyz), dtype=bool)
        i = idx[ok]
        out[ok] = self.filled[i[:, 0], i[:, 1], i[:, 2]]
        return out


def filled_grid(points: np.ndarray, voxel: float, alpha: float) -> _Grid:
    """Voxelise, close with a ball of radius ``alpha``, fill in 3-D and in every z slice, drop the skin."""
    pad = int(np.ceil(alpha / voxel)) + 2
    origin = np.floor(points.min(axis=0) / voxel) * voxel - pad * voxel
    idx = np.floor((points - origin) / voxel).astype(np.int64)
    shape = idx.max(axis=0) + pad + 1
    occ = np.zeros(tuple(shape), dtype=bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    # In voxel units (squared distances are integers, so the tests are exact; in metres 3 * 0.05 != 0.15).
    # Dilation radius alpha - voxel/2: voxelising two surfaces narrows the empty gap between them by
    # about a voxel, and with the full alpha a 0.3 m pocket (the mock-up's notch) was sealed at 0.12.
    # The erosion radius is one voxel smaller than the dilation's: with equal radii the jagged discrete
    # boundary of the dilated slab leaves one-voxel slits in yawed walls open and the fill leaks.
    r = alpha / voxel - 0.5
    dil = ndimage.distance_transform_edt(~occ) <= r + 1e-9
    closed = ndimage.distance_transform_edt(dil) > max(r - 1.0, 0.0) + 1e-9
    filled = ndimage.binary_fill_holes(closed) | enclosed_in_slices(closed)
    # The closing grows every surface outward by a voxel (its erosion radius is one voxel short of its
    # dilation's). That skin seals the walls for the fills above but is not solid: a tetrahedron spanning
    # a concave corner (a notch, a step's tread, the space under a ledge, a narrow gap) has its centroid
    # there, and the mock-up read +6.4 %. So the closing's voxels that hold no point and touch the
    # unfilled space are taken off; cells the fills added are kept (the rim of a lens at an unseen
    # corner is inside the solid).
    skin = closed & ~occ & ndimage.binary_dilation(~filled)
    return _Grid(origin=origin, voxel=voxel, filled=filled & ~skin)


def enclosed_in_slices(
    walls: np.ndarray, directions: int = SLICE_DIRECTIONS, enclosure: float = SLICE_ENCLOSURE
) -> np.ndarray:
    """Empty cells of each z slice of ``walls`` (X,Y,Z bool) that are enclosed by walls in that slice.

    A cell is enclosed when, of ``directions`` rays cast from it within its slice, at least a fraction
    ``enclosure`` hit a wall (ray-stabbing vote, as in Nooruddin & Turk's volumetric model repair). Unlike
    filling the slice's holes, this tolerates gaps of any width in the outline (a wall strip never seen,
    a hidden concave corner): only the few rays that leave through the gap escape, so the inside of a
    ring with gaps is filled except a lens next to each gap (where the gap spans more than the escaping
    angle, 2·pi·(1 - enclosure)), and a closed ring's inside is filled exactly as before. Outside a
    solid, a cell is at most 3/4 enclosed next to a right-angled concave corner (an L's notch, a missing
    block) and about 0.7 midway between the mock-up's pillar and its far face, so the default 7/8 keeps
    those open. Filled although outside: a pocket deeper than about 2.4 times its width (its opening
    spans < 45°) and the middle of a passage between two walls longer than about 5 times its width.
    Rays are marched at half a cell, so they cannot slip through a closed wall (at least 2 cells thick).
    """
    nx, ny, _ = walls.shape
    hits = np.zeros(walls.shape, dtype=np.int16)
    reach = float(np.hypot(nx, ny))
    for a in np.arange(directions) * (2.0 * np.pi / directions):
        c, s = np.cos(a), np.sin(a)
        hit = np.zeros(walls.shape, dtype=bool)
        done: set[tuple[int, int]] = set()
        for t in np.arange(0.5, reach, 0.5):
            dx, dy = round(float(t * c)), round(float(t * s))
            if abs(dx) >= nx or abs(dy) >= ny:
                break
            if (dx, dy) in done:
                continue
            done.add((dx, dy))
            # hit[i, j] |= walls[i + dx, j + dy]
            src = walls[max(dx, 0) : nx + min(dx, 0), max(dy, 0) : ny + min(dy, 0)]
            hit[max(-dx, 0) : nx + min(-dx, 0), max(-dy, 0) : ny + min(-dy, 0)] |= src
        hits += hit
    return ~walls & (hits >= enclosure * directions - 1e-9)


def _boundary(
    pts: np.ndarray, simplices: np.ndarray, neighbors: np.ndarray, solid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    faces = []
    for j in range(4):
        nb = neighbors[:, j]
        out = solid & ((nb < 0) | ~solid[np.maximum(nb, 0)])
        if not out.any():
            continue
        others = [k for k in range(4) if k != j]
        tri = simplices[out][:, others]
        opp = pts[simplices[out][:, j]]
        a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
        normal = np.cross(b - a, c - a)
        flip = np.einsum("ij,ij->i", normal, a - opp) < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]
        faces.append(tri)
    if not faces:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    f = np.vstack(faces)
    f = f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]
    used, inverse = np.unique(f.reshape(-1), return_inverse=True)
    return pts[used], inverse.reshape(-1, 3).astype(np.int64)


def _voxel_mesh(grid: _Grid) -> tuple[np.ndarray, np.ndarray]:
    """Boundary faces of a filled voxel grid as triangles (two per exposed voxel face)."""
    f = np.pad(grid.filled, 1)
    verts: dict[tuple[int, int, int], int] = {}
    tris: list[tuple[int, int, int]] = []

    def vid(p: tuple[int, int, int]) -> int:
        if p not in verts:
            verts[p] = len(verts)
        return verts[p]

    for axis in range(3):
        diff = np.diff(f.astype(np.int8), axis=axis)
        for sign in (1, -1):  # +1: filled -> empty along +axis (face normal +axis)
            for cell in np.argwhere(diff == -sign):
                base = list(cell)
                base[axis] += 1  # the face plane between cell and cell+1 (in padded coordinates)
                u, w = [(axis + 1) % 3, (axis + 2) % 3]
                corners = []
                for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    q = list(base)
                    q[u] += du
                    q[w] += dw
                    corners.append(vid((q[0], q[1], q[2])))
                if sign < 0:
                    corners = corners[::-1]
                tris += [(corners[0], corners[1], corners[2]), (corners[0], corners[2], corners[3])]
    if not tris:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v = (np.array(list(verts.keys()), dtype=float) - 1.0) * grid.voxel + grid.origin
    return v, np.array(tris, dtype=np.int64)


def _empty(params: ShapeParams, n_points: int) -> AlphaShape:
    return AlphaShape(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), 0.0, 0.0, n_points, 0, 0, 0, params)


def clusters(points: np.ndarray, gap: float) -> list[np.ndarray]:
    """Split ``points`` into groups separated by at least ``gap`` (index arrays, deterministic order).

    Points are binned in cubes of edge ``gap``; groups are the 26-connected components of occupied cubes,
    so two groups are at least ``gap`` apart.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return []
    cell = np.floor((pts - pts.min(axis=0)) / gap).astype(np.int64)
    grid = np.zeros(tuple(cell.max(axis=0) + 1), dtype=bool)
    grid[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    of_point = labels[cell[:, 0], cell[:, 1], cell[:, 2]]
    return [np.flatnonzero(of_point == k) for k in range(1, n + 1)]


def alpha_shape(points: np.ndarray, params: ShapeParams | None = None, **overrides: object) -> AlphaShape:
    """Build the filled alpha shape of ``points`` (N,3); ``overrides`` replace fields of ``params``.

    Groups of points farther apart than 2·alpha + 2 voxels (at least 0.5 m) — separate structures — are
    shaped one by one: the result is the same (nothing can bridge such a gap) and the voxel grids stay
    the size of one structure instead of the whole world. Never raises on degenerate input (fewer than 4
    points, all coplanar): returns an empty shape with volume 0.
    """
    p = params or ShapeParams()
    if overrides:
        p = ShapeParams(**{**p.__dict__, **overrides})
    if p.fill not in FILL_METHODS:
        raise ValueError(f"fill must be one of {FILL_METHODS}, got {p.fill!r}")
    if p.alpha <= 0 or p.voxel <= 0:
        raise ValueError("alpha and voxel must be positive")
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if p.downsample:
        pts = voxel_downsample(pts, p.voxel)
    if p.ground_z is not None:
        pts = extend_to_ground(pts, p.ground_z, p.voxel, p.ground_reach)
    groups = clusters(pts, max(0.5, 2.0 * p.alpha + 2.0 * p.voxel))
    if len(groups) <= 1:
        return _alpha_shape_one(pts, p)
    parts = [_alpha_shape_one(pts[g], p) for g in groups]
    offsets = np.cumsum([0] + [len(s.vertices) for s in parts])
    return AlphaShape(
        vertices=np.vstack([s.vertices for s in parts]),
        faces=np.vstack([s.faces + off for s, off in zip(parts, offsets, strict=False)]).astype(np.int64),
        volume=float(sum(s.volume for s in parts)),
        volume_tetra=float(sum(s.volume_tetra for s in parts)),
        n_points=len(pts),
        n_tetra=sum(s.n_tetra for s in parts),
        n_complex=sum(s.n_complex for s in parts),
        n_enclosed=sum(s.n_enclosed for s in parts),
        params=p,
    )


def _alpha_shape_one(pts: np.ndarray, p: ShapeParams) -> AlphaShape:
    """:func:`alpha_shape` of one group of prepared (downsampled, ground-extended) points."""
    if len(pts) < 4:
        return _empty(p, len(pts))
    if p.denoise:
        pts = denoise_cloud(pts, p.denoise_radius or 2.0 * p.voxel)
    grid = filled_grid(pts, p.voxel, p.alpha) if p.fill in ("hybrid", "voxel") else None
    if p.fill == "voxel":
        assert grid is not None
        # A voxel count overshoots by ~half a voxel of skin (the occupied voxels straddle the surface).
        v, f = _voxel_mesh(grid)
        vol = float(grid.filled.sum()) * p.voxel**3
        return AlphaShape(v, f, vol, vol, len(pts), 0, 0, 0, p)
    try:
        tri = Delaunay(pts)
    except (QhullError, ValueError):
        return _empty(p, len(pts))
    simplices = tri.simplices.astype(np.int64)
    neighbors = tri.neighbors.astype(np.int64)
    radius, volume, centroid = _tetra_geometry(pts, simplices)
    kept = radius < p.alpha
    enclosed = ~kept & ~_flood_exterior(neighbors, kept, _face_radius(pts, simplices) >= p.alpha)
    if grid is not None:
        # A large tetrahedron spanning a concave notch can have its centroid near a wall, inside the
        # closing's bulge; test the centroid and the points halfway to each vertex.
        probe = ~kept & grid.lookup(centroid)
        for j in range(4):
            probe &= grid.lookup(0.5 * (centroid + pts[simplices[:, j]]))
        enclosed |= probe
    solid = kept | enclosed
    v, f = _boundary(pts, simplices, neighbors, solid)
    tet_volume = float(volume[solid].sum())
    return AlphaShape(
        vertices=v,
        faces=f,
        volume=tet_volume,
        volume_tetra=tet_volume,
        n_points=len(pts),
        n_tetra=len(simplices),
        n_complex=int(kept.sum()),
        n_enclosed=int(enclosed.sum()),
        params=p,
    )


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of a triangle mesh (zero for isolated vertices)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def denoise_cloud(points: np.ndarray, radius: float, planarity: float = 0.15) -> np.ndarray:
    """Project each point onto the plane fitted to its neighbours within ``radius``, where it is planar.

    Why: the alpha complex's surface passes through the *outermost* of the noisy points, which biases
    the volume outwards by about 1.5 sigma times the area (+6% for a 1.2 m³ box at 5 mm noise).
    A point is moved only when its neighbourhood is planar enough (smallest covariance eigenvalue below
    ``planarity`` of their sum); 0.15 also lets points near edges move onto a plane that cuts the edge
    slightly, which offsets the noise that still pushes corners out. Radius 2 voxels and 0.15 were
    chosen by a sweep on the boxes and L-prisms of the tests (see docs/report.md).
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float)
    tree = cKDTree(pts)
    lists = tree.query_ball_point(pts, radius)
    out = pts.copy()
    for i, nbrs in enumerate(lists):
        if len(nbrs) < 6:
            continue
        q = pts[nbrs]
        m = q.mean(axis=0)
        w, vec = np.linalg.eigh(np.cov((q - m).T))
        if w[0] < planarity * w.sum():
            n = vec[:, 0]
            out[i] -= np.dot(pts[i] - m, n) * n
    return out


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume enclosed by an outward-oriented triangle mesh (divergence theorem)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return 0.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def write_stl(
    path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray, name: str = "flie"
) -> Path:
    """Write a binary STL (what slicers, MeshLab and CloudCompare read)."""
    path = Path(path)
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    rec = np.zeros(len(f), dtype=_STL_RECORD)
    rec["n"] = n
    rec["v"] = np.stack([a, b, c], axis=1)
    head = name.encode("ascii", errors="replace")[:80].ljust(80, b" ")
    with open(path, "wb") as out:
        out.write(head + struct.pack("<I", len(f)) + rec.tobytes())
    return path


def read_stl(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a binary STL back as (vertices (3F,3), faces (F,3)); vertices are not merged."""
    data = Path(path).read_bytes()
    (count,) = struct.unpack_from("<I", data, 80)
    rec = np.frombuffer(
        data, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")], count=count, offset=84
    )
    v = rec["v"].reshape(-1, 3).astype(float)
    return v, np.arange(3 * count, dtype=np.int64).reshape(-1, 3)


def write_shape(shape: AlphaShape, path: str | os.PathLike[str], binary: bool = True) -> Path:
    """Write the shape's boundary mesh: ``.stl`` by suffix, otherwise PLY (volume in a header comment)."""
    path = Path(path)
    if path.suffix.lower() == ".stl":
        return write_stl(path, shape.vertices, shape.faces)
    p = shape.params
    comments = (
        f"flie-bt alpha shape volume_m3 {shape.volume!r}",
        f"alpha {p.alpha!r} voxel {p.voxel!r} fill {p.fill} ground_z {p.ground_z!r}",
    )
    return write_ply(path, shape.vertices, shape.faces, binary=binary, comments=comments)
