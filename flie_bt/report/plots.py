"""The paper's figures from a run's telemetry (matplotlib, Agg: no display needed).

Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas, never through ``pyplot``: no global
state, no GUI backend, safe in tests and on a headless runner. Each function writes one PNG and returns
its path; :func:`make_plots` writes them all.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flie_bt.report.metrics import behaviour_mask
from flie_bt.report.shape import AlphaShape
from flie_bt.report.telemetry import Telemetry
from flie_bt.report.truth import StructureTruth

DPI = 110
_META = {"Software": None}  # keep the PNG bytes free of the matplotlib version string


def _figure(size: tuple[float, float] = (8.0, 4.5)) -> Figure:
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", metadata=_META)
    return path


def _no_data(ax, text: str = "no data") -> None:
    put = getattr(ax, "text2D", ax.text)  # 3-D axes place screen text with text2D
    put(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.5")


def _break_wraps(angle: np.ndarray) -> np.ndarray:
    """Degrees, with NaN inserted where the angle wraps so the line does not jump across the plot."""
    a = np.degrees(np.asarray(angle, dtype=float)).copy()
    jump = np.abs(np.diff(a)) > 180.0
    a[1:][jump] = np.nan
    return a


def plot_similarity(tel: Telemetry, path: str | os.PathLike[str]) -> Path:
    """Similarity γ of each scored candidate against the dynamic threshold; revisits marked."""
    fig = _figure()
    ax = fig.add_subplot()
    t, sim, thr = tel["t"], tel["similarity"], tel["threshold"]
    ok = np.isfinite(sim)
    if ok.any() or np.isfinite(thr).any():
        ax.plot(t[ok], sim[ok], ".", ms=4, color="tab:blue", label="similarity γ")
        ax.plot(t, thr, "-", lw=1.5, color="tab:orange", label="dynamic threshold")
        rev = tel["revisit"] > 0
        if rev.any():
            ax.plot(t[rev], sim[rev], "*", ms=13, color="tab:red", label="revisit", zorder=5)
            for tr in t[rev]:
                ax.axvline(tr, color="tab:red", lw=0.6, ls=":")
        ax.legend(loc="upper right")
    else:
        _no_data(ax, "no scene-recognition scores")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("similarity")
    ax.set_ylim(0.0, 1.05)
    ax.set_title("Scene recognition: similarity vs dynamic threshold")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_path_3d(
    tel: Telemetry, path: str | os.PathLike[str], cloud: np.ndarray | None = None, max_cloud: int = 4000
) -> Path:
    """Commanded vs flown 3-D path, over a (subsampled) merged cloud."""
    fig = _figure((7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    if cloud is not None and len(cloud):
        step = max(1, len(cloud) // max_cloud)
        c = cloud[::step]
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=1, c="0.65", alpha=0.4, label="merged cloud")
    p, cmd = tel.position(), tel.commanded()
    ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=1.4, color="tab:blue", label="flown")
    ok = np.all(np.isfinite(cmd), axis=1)
    if ok.any():
        ax.plot(cmd[ok, 0], cmd[ok, 1], cmd[ok, 2], "--", lw=1.0, color="tab:orange", label="commanded")
        # Distinct commanded references are the view poses and waypoints (marked unless they stream).
        keep = np.ones(ok.sum(), dtype=bool)
        keep[1:] = np.any(np.diff(cmd[ok], axis=0) != 0, axis=1)
        w = cmd[ok][keep]
        if len(w) <= 300:
            ax.scatter(w[:, 0], w[:, 1], w[:, 2], s=10, color="tab:orange")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    pts = [q for q in (p, cmd[ok] if ok.any() else None, cloud) if q is not None and len(q)]
    if pts:
        allp = np.vstack(pts)
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        if len(allp):
            lo, hi = allp.min(axis=0), allp.max(axis=0)
            ax.set_box_aspect(np.maximum(hi - lo, 0.2))
    ax.legend(loc="upper left")
    ax.set_title("Commanded vs flown path")
    return _save(fig, path)


def plot_standoff(
    tel: Telemetry,
    path: str | os.PathLike[str],
    desired: float = 1.0,
    behaviours: Sequence[str] = ("Inspect",),
) -> Path:
    """Distance to the point of interest during inspection vs the desired standoff d_safety."""
    fig = _figure()
    ax = fig.add_subplot()
    t, d = tel["t"], tel["dist_poi"]
    insp = behaviour_mask(tel["behaviour"], behaviours) & np.isfinite(d)
    other = ~insp & np.isfinite(d)
    ax.axhline(desired, color="tab:green", lw=1.5, label=f"desired {desired:g} m")
    if other.any():
        ax.plot(t[other], d[other], ".", ms=2, color="0.7", label="distance (other behaviours)")
    if insp.any():
        ax.plot(t[insp], d[insp], ".", ms=3, color="tab:blue", label="distance during inspection")
    if not (insp.any() or other.any()):
        _no_data(ax, "no point of interest recorded")
    if insp.any():  # frame the inspection; a stale POI while exploring may lie metres away
        lo, hi = min(float(d[insp].min()), desired), max(float(d[insp].max()), desired)
        ax.set_ylim(lo - 0.1 - 0.1 * (hi - lo), hi + 0.1 + 0.1 * (hi - lo))
    ax.legend(loc="upper right")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance to point of interest (m)")
    ax.set_title("Standoff vs desired")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_yaw(tel: Telemetry, path: str | os.PathLike[str]) -> Path:
    """Commanded vs actual yaw (degrees, wrapped to ±180)."""
    fig = _figure()
    ax = fig.add_subplot()
    t = tel["t"]
    ax.plot(t, _break_wraps(tel["yaw"]), "-", lw=1.4, color="tab:blue", label="actual")
    ax.plot(t, _break_wraps(tel["cmd_yaw"]), "--", lw=1.2, color="tab:orange", label="commanded")
    ax.set_ylim(-185, 185)
    ax.set_yticks(range(-180, 181, 90))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("yaw (deg)")
    ax.set_title("Commanded vs actual yaw")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _box_outline(box: np.ndarray) -> np.ndarray:
    cx, cy, _, sx, sy, _, yaw = box
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * [sx / 2, sy / 2]
    return corners @ np.array([[c, s], [-s, c]]) + [cx, cy]


def plot_topdown(
    tel: Telemetry,
    path: str | os.PathLike[str],
    structures: Sequence[StructureTruth] = (),
    cloud: np.ndarray | None = None,
    max_cloud: int = 20000,
) -> Path:
    """Top-down path (commanded and flown) over the structures' footprints and the cloud."""
    fig = _figure((7.0, 7.0))
    ax = fig.add_subplot()
    if cloud is not None and len(cloud):
        c = cloud[:: max(1, len(cloud) // max_cloud)]
        ax.scatter(c[:, 0], c[:, 1], s=0.5, c="0.6", alpha=0.5, label="merged cloud")
    for k, s in enumerate(structures):
        color = f"C{(k + 2) % 10}"
        if len(s.boxes):
            for j, b in enumerate(s.boxes):
                o = _box_outline(b)
                ax.fill(o[:, 0], o[:, 1], color=color, alpha=0.25, lw=0)
                ax.plot(o[:, 0], o[:, 1], color=color, lw=1.0, label=s.name if j == 0 else None)
        elif len(s.surface_points):
            xy = s.surface_points[:, :2]
            ax.scatter(xy[:, 0], xy[:, 1], s=0.5, color=color, label=s.name)
    p, cmd = tel.position(), tel.commanded()
    ax.plot(p[:, 0], p[:, 1], "-", lw=1.3, color="tab:blue", label="flown")
    ok = np.all(np.isfinite(cmd), axis=1)
    if ok.any():
        ax.plot(cmd[ok, 0], cmd[ok, 1], "--", lw=1.0, color="tab:orange", label="commanded")
    if len(p):
        ax.plot(p[0, 0], p[0, 1], "o", color="k", label="start")
        ax.plot(p[-1, 0], p[-1, 1], "x", color="k", ms=8, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Top-down path over the structures")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_shape(vertices: np.ndarray, faces: np.ndarray, path: str | os.PathLike[str], volume: float) -> Path:
    """The filled alpha shape's boundary mesh, shaded (the paper's MATLAB figure)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = _figure((7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    v, f = np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f):
        tri = v[f]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        light = np.clip(n @ np.array([0.4, -0.5, 0.77]), 0.0, 1.0)
        colors = np.column_stack(
            [0.25 + 0.6 * light, 0.45 + 0.45 * light, 0.75 + 0.2 * light, np.ones(len(f))]
        )
        ax.add_collection3d(
            Poly3DCollection(tri, facecolors=colors, edgecolors=(0, 0, 0, 0.15), linewidths=0.2)
        )
        lo, hi = v.min(axis=0), v.max(axis=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(np.maximum(hi - lo, 0.1))
    else:
        _no_data(ax, "empty shape")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"Alpha shape, interior filled: {volume:.3f} m³")
    return _save(fig, path)


PLOT_FILES = ("similarity.png", "path_3d.png", "standoff.png", "yaw.png", "topdown.png", "shape.png")


def make_plots(
    tel: Telemetry,
    out_dir: str | os.PathLike[str],
    structures: Sequence[StructureTruth] = (),
    cloud: np.ndarray | None = None,
    desired_standoff: float = 1.0,
    standoff_behaviours: Sequence[str] = ("Inspect",),
    shape: AlphaShape | None = None,
) -> list[Path]:
    """Write the figures of :data:`PLOT_FILES` into ``out_dir`` (shape.png only given a shape)."""
    out = Path(out_dir)
    paths = [
        plot_similarity(tel, out / "similarity.png"),
        plot_path_3d(tel, out / "path_3d.png", cloud),
        plot_standoff(tel, out / "standoff.png", desired_standoff, standoff_behaviours),
        plot_yaw(tel, out / "yaw.png"),
        plot_topdown(tel, out / "topdown.png", structures, cloud),
    ]
    if shape is not None:
        paths.append(plot_shape(shape.vertices, shape.faces, out / "shape.png", shape.volume))
    return paths
