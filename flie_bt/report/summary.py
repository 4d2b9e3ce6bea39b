"""summary.json: the numbers that judge a run, computed only from the run directory's files.

Why only from files: ``flie-bt report RUN_DIR`` must give the very summary the run wrote (and a run
killed before it could write one still gets one). :func:`rebuild_summary` reads ``run.json``,
``telemetry.csv``, ``cloud.ply`` (or the raw ``cloud_frames.f32`` of a killed run) and ``truth.npz``,
recomputes the alpha shape and the metrics, and rewrites ``shape.ply``/``shape.stl``, ``plots/`` and
``summary.json``. The recorder's ``finish`` calls the same function, so written == rebuilt by design.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.report import metrics
from flie_bt.report.ply import read_ply, write_ply
from flie_bt.report.shape import AlphaShape, ShapeParams, alpha_shape, voxel_downsample, write_shape
from flie_bt.report.telemetry import Telemetry, read_telemetry
from flie_bt.report.truth import StructureTruth, load_truth

# File names inside a run directory.
RUN_INFO = "run.json"
TELEMETRY = "telemetry.csv"
TREE_LOG = "tree.log"
CLOUD = "cloud.ply"
CLOUD_FRAMES = "cloud_frames.f32"  # raw float32 xyz appended per frame; survives a kill
SHAPE_PLY = "shape.ply"
SHAPE_STL = "shape.stl"
TRUTH = "truth.npz"
SUMMARY = "summary.json"
PLOTS = "plots"

#: The keys every summary has, in this order (more follow them).
SUMMARY_KEYS = (
    "outcome",
    "sim_time_s",
    "wall_time_s",
    "structures_inspected",
    "structures_total",
    "loops",
    "view_poses",
    "standoff_error_mean_m",
    "standoff_error_max_m",
    "min_clearance_m",
    "coverage",
    "coverage_per_structure",
    "volume_m3",
    "volume_truth_m3",
    "volume_error",
    "path_length_m",
    "collisions",
    "nmpc_solve_ms_median",
    "nmpc_failures",
    "safety_interventions",
    "safety_reroutes",
)


def _default_shape() -> ShapeParams:
    return ShapeParams(ground_z=0.0)


@dataclass(frozen=True)
class ReportParams:
    """How a run is judged. Stored in ``run.json`` so that a rebuild judges it the same way.

    - ``desired_standoff``: d_safety (m) the standoff error is measured against.
    - ``standoff_behaviours``: rows whose active behaviour contains one of these count for the standoff.
    - ``coverage_tolerance``: a truth sample is covered when a cloud point lies within this (m).
    - ``coverage_sides_only`` / ``coverage_min_z``: judge the side surfaces above the filter's ground
      mask, i.e. what a level camera can see.
    - ``coverage_gap_factor``: side surfaces facing another box nearer than this many times
      ``desired_standoff`` are left out of the coverage (no pose holds the standoff in front of them:
      the loop passes such a yard by); their share is ``coverage_gap_fraction``. None: all sides count.
    - ``inspected_coverage``: a structure counts as inspected when its coverage reaches this.
    - ``settled_tolerance``: rows with the vehicle this close (m) to its reference are "at a view pose"
      for ``standoff_error_settled_*``.
    - ``merge_voxel``: leaf (m) of the merged cloud written to cloud.ply (None: every point kept).
    - ``shape``: the alpha-shape settings; structures stand on the ground, so ``ground_z=0``.
    """

    desired_standoff: float = 1.0
    standoff_behaviours: tuple[str, ...] = ("Inspect",)
    coverage_tolerance: float = 0.1
    coverage_sides_only: bool = True
    coverage_min_z: float | None = 0.2
    coverage_gap_factor: float | None = 2.0
    inspected_coverage: float = 0.5
    settled_tolerance: float = 0.1
    merge_voxel: float | None = 0.02
    shape: ShapeParams = field(default_factory=_default_shape)
    write_stl: bool = True

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["standoff_behaviours"] = list(self.standoff_behaviours)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ReportParams:
        d = dict(data)
        if "shape" in d and isinstance(d["shape"], Mapping):
            d["shape"] = ShapeParams(**d["shape"])
        if "standoff_behaviours" in d:
            d["standoff_behaviours"] = tuple(d["standoff_behaviours"])
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})


def _clean(x: Any) -> Any:
    """JSON-safe, rounded: NaN/inf -> None (strict JSON has no NaN), floats to 6 decimals."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.integer | bool | np.bool_):
        return x.item() if isinstance(x, np.generic) else x
    if isinstance(x, float | np.floating):
        x = float(x)
        return None if not math.isfinite(x) else round(x, 6)
    return x


def _count_column(tel: Telemetry, name: str) -> int:
    v = tel[name]
    return int(v.max()) if len(v) and v.max() > 0 else 0


def _marks(value: Any) -> list[str]:
    return [m for m in str(value).split(";") if m]


def compute_summary(
    tel: Telemetry,
    cloud: np.ndarray,
    structures: Sequence[StructureTruth],
    info: Mapping[str, Any] | None = None,
    params: ReportParams | None = None,
    shape: AlphaShape | None = None,
) -> dict[str, Any]:
    """The summary of a run from its telemetry, merged cloud, truth and run info.

    Counters: ``loops`` and ``view_poses`` are the largest values of the telemetry's running counters
    (``loop``, ``view_pose``); when a run did not fill them, ``loops`` falls back to revisits + 1 (if
    any inspection happened) and ``view_poses`` to the number of distinct commanded references during
    inspection.
    """
    info = dict(info or {})
    params = params or ReportParams()
    if shape is None:
        shape = alpha_shape(cloud, params.shape)
    n = len(tel)
    outcome = info.get("outcome") or "incomplete"
    if outcome == "running":  # run.json never got its final word: the run was killed
        outcome = "incomplete"
    wall = info.get("wall_time_s")
    if wall is None and n:
        wall = float(np.nanmax(tel["wall_t"])) if np.isfinite(tel["wall_t"]).any() else None
    insp = metrics.behaviour_mask(tel["behaviour"], params.standoff_behaviours)
    s_mean, s_max = metrics.standoff_errors(tel["dist_poi"], params.desired_standoff, insp)
    lag = np.linalg.norm(tel.position() - tel.commanded(), axis=1)
    settled = insp & (lag <= params.settled_tolerance)  # NaN lag (no reference) compares False
    st_mean, st_max = metrics.standoff_errors(tel["dist_poi"], params.desired_standoff, settled)
    gap = None if params.coverage_gap_factor is None else params.coverage_gap_factor * params.desired_standoff
    cov = metrics.coverage(
        cloud, structures, params.coverage_tolerance, params.coverage_sides_only, params.coverage_min_z, gap
    )
    loops = _count_column(tel, "loop")
    if loops == 0 and insp.any():
        loops = metrics.rising_edges(tel["revisit"]) + 1
    view_poses = _count_column(tel, "view_pose")
    if view_poses == 0 and insp.any():
        cmd = tel.commanded()[insp]
        cmd = cmd[np.all(np.isfinite(cmd), axis=1)]
        view_poses = len(np.unique(cmd, axis=0)) if len(cmd) else 0
    solve = tel["nmpc_solve_ms"]
    solve = solve[np.isfinite(solve)]
    truth_volume = float(sum(s.volume for s in structures)) if structures else math.nan
    summary: dict[str, Any] = {
        "outcome": outcome,
        "sim_time_s": metrics.mission_time(tel["t"]),
        "wall_time_s": wall,
        "structures_inspected": sum(1 for v in cov.per_structure.values() if v >= params.inspected_coverage),
        "structures_total": len(structures),
        "loops": loops,
        "view_poses": view_poses,
        "standoff_error_mean_m": s_mean,
        "standoff_error_max_m": s_max,
        "min_clearance_m": metrics.min_clearance(tel.true_position(), structures),
        "coverage": cov.mean,
        "coverage_per_structure": cov.per_structure,
        "volume_m3": shape.volume,
        "volume_truth_m3": truth_volume,
        "volume_error": (shape.volume / truth_volume - 1.0) if truth_volume > 0 else math.nan,
        "path_length_m": metrics.path_length(tel.true_position()),
        "collisions": metrics.rising_edges(tel["collision"]),
        "nmpc_solve_ms_median": float(np.median(solve)) if len(solve) else math.nan,
        # A tick may hold several solves: the backend's running count wins when it was recorded.
        "nmpc_failures": max(
            int(np.count_nonzero(tel["nmpc_ok"] == 0)), _count_column(tel, "nmpc_fail_count")
        ),
        # The safety layer (flie_bt.safety): every reroute, refused reference and stop, and the reroutes.
        "safety_interventions": sum(len(_marks(v)) for v in tel["safety"]),
        "safety_reroutes": sum(_marks(v).count("reroute") for v in tel["safety"]),
        # At the view poses only (vehicle within settled_tolerance of its reference): the planner's
        # standoff, without the transients between poses.
        "standoff_error_settled_mean_m": st_mean,
        "standoff_error_settled_max_m": st_max,
        # Bookkeeping: what the numbers above were computed from.
        "telemetry_rows": n,
        "telemetry_torn": tel.torn,
        "cloud_points": len(cloud),
        "shape_faces": len(shape.faces),
        "alpha_m": params.shape.alpha,
        "shape_fill": params.shape.fill,
        "shape_ground_z": params.shape.ground_z,
        "coverage_tolerance_m": params.coverage_tolerance,
        "coverage_gap_fraction": cov.gap_fraction,
        "desired_standoff_m": params.desired_standoff,
    }
    for k in ("mission", "world", "backend", "seed"):
        if k in info:
            summary[k] = info[k]
    return _clean(summary)


def write_summary(path: str | os.PathLike[str], summary: Mapping[str, Any]) -> Path:
    """Write ``summary`` as indented JSON, atomically (a reader never sees half a file)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_summary(path: str | os.PathLike[str]) -> dict[str, Any]:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def read_run_info(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """``run.json`` (empty when missing)."""
    p = Path(run_dir) / RUN_INFO
    return json.loads(p.read_text(encoding="utf-8")) if p.exists() else {}


def write_run_info(run_dir: str | os.PathLike[str], info: Mapping[str, Any]) -> Path:
    return write_summary(Path(run_dir) / RUN_INFO, _clean(dict(info)))


def read_cloud_frames(path: str | os.PathLike[str]) -> np.ndarray:
    """The raw appended float32 xyz triples (a torn last triple is dropped)."""
    data = Path(path).read_bytes()
    n = len(data) // 12
    return np.frombuffer(data[: n * 12], dtype="<f4").reshape(-1, 3).astype(float)


def merge_cloud(run_dir: str | os.PathLike[str], params: ReportParams | None = None) -> np.ndarray:
    """Write ``cloud.ply`` from ``cloud_frames.f32`` (voxel-merged at ``merge_voxel``) and return it."""
    params = params or ReportParams()
    run = Path(run_dir)
    raw = read_cloud_frames(run / CLOUD_FRAMES) if (run / CLOUD_FRAMES).exists() else np.zeros((0, 3))
    merged = voxel_downsample(raw, params.merge_voxel) if params.merge_voxel else raw
    write_ply(run / CLOUD, merged, comments=("flie-bt merged world-frame cloud (ENU, m)",))
    return read_ply(run / CLOUD).vertices  # as a rebuild will read it (float32 on disk)


def rebuild_summary(
    run_dir: str | os.PathLike[str], write: bool = True, plots: bool = True, shape_files: bool = True
) -> dict[str, Any]:
    """Recompute everything derived from a run directory's recorded files; returns the summary.

    ``write``: rewrite summary.json; ``shape_files``: rewrite shape.ply (and shape.stl);
    ``plots``: rewrite plots/*.png. A missing telemetry file raises FileNotFoundError.
    """
    run = Path(run_dir)
    info = read_run_info(run)
    params = ReportParams.from_dict(info.get("report_params", {}))
    tel = read_telemetry(run / TELEMETRY)
    cloud = read_ply(run / CLOUD).vertices if (run / CLOUD).exists() else merge_cloud(run, params)
    structures = load_truth(run / TRUTH) if (run / TRUTH).exists() else []
    shape = alpha_shape(cloud, params.shape)
    if shape_files:
        write_shape(shape, run / SHAPE_PLY)
        if params.write_stl:
            write_shape(shape, run / SHAPE_STL)
    summary = compute_summary(tel, cloud, structures, info, params, shape)
    if write:  # before the plots: a plotting failure must not cost the summary
        write_summary(run / SUMMARY, summary)
    if plots:
        from flie_bt.report.plots import make_plots

        make_plots(
            tel, run / PLOTS, structures, cloud, params.desired_standoff, params.standoff_behaviours, shape
        )
    return summary


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as an aligned two-column table, for a terminal."""
    rows = []
    for k, v in summary.items():
        if isinstance(v, dict):
            if not v:
                rows.append((k, "-"))
            for name, x in v.items():
                rows.append((f"{k}[{name}]", _fmt(x)))
        else:
            rows.append((k, _fmt(v)))
    width = max(len(k) for k, _ in rows) if rows else 0
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.1f}"
    return str(v)
