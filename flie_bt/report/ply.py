"""PLY files for point clouds and triangle meshes (the format CloudCompare, MeshLab and Open3D read).

Why our own writer: the format is small, and a hand-written one keeps the dependency list short and the
bytes deterministic. We write ``binary_little_endian`` (default) or ``ascii``; vertices are
``float x, y, z`` (float32, or ``double`` on request), optional ``uchar red, green, blue``, faces are
``list uchar int vertex_indices`` — the layout CloudCompare itself writes. The reader accepts the same
plus the common variants (any scalar types, ``vertex_index`` as the list name, big-endian, extra
properties, which it skips).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


@dataclass
class PlyData:
    """What a PLY file holds: (N,3) vertices, optional (N,3) uint8 colours, optional (M,3) faces."""

    vertices: np.ndarray
    colors: np.ndarray | None = None
    faces: np.ndarray | None = None
    comments: tuple[str, ...] = ()


def write_ply(
    path: str | os.PathLike[str],
    vertices: np.ndarray,
    faces: np.ndarray | None = None,
    colors: np.ndarray | None = None,
    binary: bool = True,
    double: bool = False,
    comments: tuple[str, ...] = (),
) -> Path:
    """Write a point cloud (``faces=None``) or a triangle mesh to ``path``; returns the path.

    ``double=True`` writes float64 coordinates (CloudCompare reads both; float32 keeps files small and
    loses < 1 µm at 10 m).
    """
    path = Path(path)
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    n = len(v)
    c = None if colors is None else np.asarray(colors).reshape(-1, 3)
    if c is not None:
        if len(c) != n:
            raise ValueError(f"{len(c)} colours for {n} vertices")
        if c.dtype.kind == "f":
            c = np.clip(np.round(c * 255.0 if c.max(initial=0) <= 1.0 else c), 0, 255)
        c = c.astype(np.uint8)
    f = None if faces is None else np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f is not None and len(f) and (f.min() < 0 or f.max() >= n):
        raise ValueError("face index out of range")
    ftype = "double" if double else "float"
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0"]
    header += [f"comment {line}" for line in comments]
    header += [f"element vertex {n}"] + [f"property {ftype} {a}" for a in "xyz"]
    if c is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    if f is not None:
        header += [f"element face {len(f)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    head = ("\n".join(header) + "\n").encode("ascii")
    with open(path, "wb") as out:
        out.write(head)
        if binary:
            fields = [(a, "<f8" if double else "<f4") for a in "xyz"]
            if c is not None:
                fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
            rec = np.empty(n, dtype=fields)
            for i, a in enumerate("xyz"):
                rec[a] = v[:, i]
            if c is not None:
                rec["red"], rec["green"], rec["blue"] = c[:, 0], c[:, 1], c[:, 2]
            out.write(rec.tobytes())
            if f is not None:
                frec = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
                frec["n"] = 3
                frec["i"] = f
                out.write(frec.tobytes())
        else:
            fmt = "%.17g" if double else "%.9g"
            lines = []
            for i in range(n):
                row = " ".join(fmt % x for x in v[i])
                if c is not None:
                    row += " " + " ".join(str(int(x)) for x in c[i])
                lines.append(row)
            if f is not None:
                lines += [f"3 {a} {b} {d}" for a, b, d in f]
            out.write(("\n".join(lines) + ("\n" if lines else "")).encode("ascii"))
    return path


def _read_header(data: bytes) -> tuple[str, list[tuple[str, int, list[tuple]]], list[str], int]:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError("not a PLY file (no 'ply' magic or no end_header)")
    nl = data.find(b"\n", end)
    body_start = nl + 1
    lines = data[:end].decode("ascii", errors="replace").replace("\r", "").split("\n")
    fmt = ""
    elements: list[tuple[str, int, list[tuple]]] = []
    comments: list[str] = []
    for line in lines[1:]:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "comment":
            comments.append(line[len("comment ") :])
        elif words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            if words[1] == "list":
                elements[-1][2].append(("list", words[4], _TYPES[words[2]], _TYPES[words[3]]))
            else:
                elements[-1][2].append(("scalar", words[2], _TYPES[words[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"unsupported PLY format {fmt!r}")
    return fmt, elements, comments, body_start


def read_ply(path: str | os.PathLike[str]) -> PlyData:
    """Read vertices (x, y, z), colours (red, green, blue) if present, and triangle faces if present.

    Faces with more than three corners are fan-triangulated.
    """
    data = Path(path).read_bytes()
    fmt, elements, comments, pos = _read_header(data)
    out: dict[str, dict[str, np.ndarray] | list] = {}
    if fmt == "ascii":
        tokens = data[pos:].split()
        k = 0
        for name, count, props in elements:
            has_list = any(p[0] == "list" for p in props)
            if not has_list:
                width = len(props)
                arr = np.asarray(tokens[k : k + count * width], dtype=float).reshape(count, width)
                k += count * width
                out[name] = {p[1]: arr[:, i] for i, p in enumerate(props)}
            else:
                rows: dict[str, list] = {p[1]: [] for p in props}
                for _ in range(count):
                    for p in props:
                        if p[0] == "list":
                            m = int(tokens[k])
                            rows[p[1]].append([int(t) for t in tokens[k + 1 : k + 1 + m]])
                            k += 1 + m
                        else:
                            rows[p[1]].append(float(tokens[k]))
                            k += 1
                out[name] = rows
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        for name, count, props in elements:
            if not any(p[0] == "list" for p in props):
                dt = np.dtype([(p[1], e + p[2]) for p in props])
                arr = np.frombuffer(data, dtype=dt, count=count, offset=pos)
                pos += dt.itemsize * count
                out[name] = {p[1]: arr[p[1]] for p in props}
            else:
                rows = {p[1]: [] for p in props}
                fast = len(props) == 1 and count > 0
                if fast:  # all triangles? read as one record array
                    _, pname, ctype, itype = props[0]
                    cdt, idt = np.dtype(e + ctype), np.dtype(e + itype)
                    first = int(np.frombuffer(data, dtype=cdt, count=1, offset=pos)[0])
                    dt = np.dtype([("n", cdt), ("i", idt, (first,))])
                    if pos + dt.itemsize * count <= len(data):
                        arr = np.frombuffer(data, dtype=dt, count=count, offset=pos)
                        if np.all(arr["n"] == first):
                            rows[pname] = arr["i"].astype(np.int64).tolist()
                            pos += dt.itemsize * count
                            out[name] = rows
                            continue
                for _ in range(count):
                    for p in props:
                        if p[0] == "list":
                            cdt, idt = np.dtype(e + p[2]), np.dtype(e + p[3])
                            m = int(np.frombuffer(data, dtype=cdt, count=1, offset=pos)[0])
                            pos += cdt.itemsize
                            rows[p[1]].append(np.frombuffer(data, dtype=idt, count=m, offset=pos).tolist())
                            pos += idt.itemsize * m
                        else:
                            sdt = np.dtype(e + p[2])
                            rows[p[1]].append(float(np.frombuffer(data, dtype=sdt, count=1, offset=pos)[0]))
                            pos += sdt.itemsize
                out[name] = rows
    vert = out.get("vertex")
    if not isinstance(vert, dict):
        raise ValueError("PLY file has no vertex element")
    vertices = np.column_stack([np.asarray(vert[a], dtype=float) for a in "xyz"]).reshape(-1, 3)
    colors = None
    if all(a in vert for a in ("red", "green", "blue")):
        colors = np.column_stack([np.asarray(vert[a]) for a in ("red", "green", "blue")]).astype(np.uint8)
    faces = None
    face = out.get("face")
    if isinstance(face, dict):
        lists = face.get("vertex_indices", face.get("vertex_index"))
        if lists is not None:
            tris = []
            for poly in lists:
                tris += [(poly[0], poly[i], poly[i + 1]) for i in range(1, len(poly) - 1)]
            faces = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    return PlyData(vertices=vertices, colors=colors, faces=faces, comments=tuple(comments))
