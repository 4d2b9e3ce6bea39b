"""The run directory: where a run's files go (:func:`default_run_dir`) and :class:`RunDirWriter`, which
writes them (docs/report.md).

The writer is fed plain values — vehicle state, reference, scores, the active behaviour's name, the
NMPC result — so it knows nothing of py_trees or a backend. Everything that a kill must not lose is on
disk as it happens: ``telemetry.csv`` (a flushed row per step), ``cloud_frames.f32`` (each frame's
points appended and flushed) and ``run.json`` (written at the start with ``outcome: "running"``).
:meth:`RunDirWriter.finish` then derives the rest by calling :func:`~flie_bt.report.summary.rebuild_summary`
— the same function ``flie-bt report RUN_DIR`` calls — so a killed run can be completed later.

Typical use (see docs/report.md)::

    rec = RunDirWriter(out_dir, truth=truth_from_world(world), info={"mission": str(path)})
    while running:
        tree.tick(); backend.advance(dt)
        rec.step(backend.time(), state=backend.state(), reference=last_reference, behaviour=active, ...)
        if new_cloud is not None: rec.add_cloud(new_cloud)
    summary = rec.finish("success")
"""

from __future__ import annotations

import datetime as _dt
import os
import re
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from flie_bt.report.summary import (
    CLOUD_FRAMES,
    TELEMETRY,
    TRUTH,
    ReportParams,
    merge_cloud,
    read_run_info,
    rebuild_summary,
    write_run_info,
)
from flie_bt.report.telemetry import TelemetryWriter
from flie_bt.report.truth import StructureTruth, save_truth


def default_run_dir(
    mission_name: str, base: str | os.PathLike[str] = "runs", now: _dt.datetime | None = None
) -> Path:
    """``runs/<UTC yyyymmdd-hhmmss>-<mission>``: sortable, and one per run."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", mission_name).strip("_") or "run"
    return Path(base) / f"{now.strftime('%Y%m%d-%H%M%S')}-{safe}"


def _utc() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


class RunDirWriter:
    """Record one run into ``run_dir`` (created; an existing telemetry file is overwritten).

    ``truth``: the world's structures (stored as truth.npz so the run can be judged later without the
    world file); ``params``: how it is judged; ``info``: anything worth keeping in run.json
    (mission, world, backend, seed...). ``fsync`` forces every row to disk (power-cut safe, slower).
    """

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        truth: Sequence[StructureTruth] = (),
        params: ReportParams | None = None,
        info: Mapping[str, Any] | None = None,
        fsync: bool = False,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.params = params or ReportParams()
        self._t0 = time.monotonic()
        self._info: dict[str, Any] = {
            "format": 1,
            **dict(info or {}),
            "outcome": "running",
            "started_utc": _utc(),
            "report_params": self.params.to_dict(),
        }
        write_run_info(self.run_dir, self._info)
        save_truth(self.run_dir / TRUTH, list(truth))
        self._telemetry = TelemetryWriter(self.run_dir / TELEMETRY, fsync=fsync)
        self._frames: IO[bytes] | None = open(self.run_dir / CLOUD_FRAMES, "wb")  # noqa: SIM115
        self._fsync = fsync
        self.cloud_points = 0
        self.summary: dict[str, Any] | None = None

    # -- while the run goes on ---------------------------------------------------------------------
    def step(
        self,
        t: float,
        state: Any = None,
        reference: Any = None,
        *,
        dist_poi: float | None = None,
        similarity: float | None = None,
        threshold: float | None = None,
        revisit: bool = False,
        behaviour: str = "",
        loop: int | None = None,
        view_pose: int | None = None,
        nmpc: Any = None,
        nmpc_solve_ms: float | None = None,
        nmpc_fail_count: int | None = None,
        collision: bool = False,
        fault: str | Sequence[str] = "",
        safety: str | Sequence[str] = "",
        true_position: Sequence[float] | np.ndarray | None = None,
    ) -> dict[str, Any]:
        """Write one telemetry row for the control step at backend time ``t``; returns the row (column ->
        value, as mission events carry it: flie_bt.report.events.Step).

        ``state``: a VehicleState (``position``, ``yaw``, optional ``velocity``, ``roll``, ``pitch``);
        ``reference``: the Reference last sent (``position``, ``yaw``) or None; ``nmpc``: the last
        NmpcResult (``ok``, ``solve_time_s``, ``status``) or None; ``nmpc_solve_ms`` overrides its
        solve time (e.g. the median of the tick's solves), ``nmpc_fail_count`` is the backend's running
        count of failed solves (a tick may hold several); ``behaviour``: the active behaviour's
        name (its class name, or a name containing it, so the standoff filter finds "Inspect");
        ``loop``/``view_pose``: running counters; ``fault``: active fault marks;
        ``safety``: the safety layer's interventions since the last row; ``true_position``: the
        simulator's ground truth (None on a real vehicle).
        """
        row: dict[str, Any] = {"t": t, "wall_t": time.monotonic() - self._t0}
        if state is not None:
            p = np.asarray(state.position, dtype=float)
            row.update(x=p[0], y=p[1], z=p[2], yaw=float(state.yaw))
            v = getattr(state, "velocity", None)
            if v is not None:
                v = np.asarray(v, dtype=float)
                row.update(vx=v[0], vy=v[1], vz=v[2])
            row.update(roll=getattr(state, "roll", None), pitch=getattr(state, "pitch", None))
        if true_position is not None:
            q = np.asarray(true_position, dtype=float)
            row.update(true_x=q[0], true_y=q[1], true_z=q[2])
        if reference is not None:
            c = np.asarray(reference.position, dtype=float)
            row.update(cmd_x=c[0], cmd_y=c[1], cmd_z=c[2], cmd_yaw=float(reference.yaw))
        if nmpc is not None:
            row.update(
                nmpc_ok=int(bool(nmpc.ok)),
                nmpc_solve_ms=1000.0 * float(nmpc.solve_time_s),
                nmpc_status=str(nmpc.status),
            )
        if nmpc_solve_ms is not None:
            row["nmpc_solve_ms"] = nmpc_solve_ms
        row.update(
            nmpc_fail_count=nmpc_fail_count,
            dist_poi=dist_poi,
            similarity=similarity,
            threshold=threshold,
            revisit=int(bool(revisit)),
            behaviour=behaviour,
            loop=loop,
            view_pose=view_pose,
            collision=int(bool(collision)),
            fault=fault if isinstance(fault, str) else ";".join(fault),
            safety=safety if isinstance(safety, str) else ";".join(safety),
        )
        self._telemetry.write_row(row)
        return row

    def add_cloud(self, points: np.ndarray) -> None:
        """Append one frame's world-frame points (the filtered P_c a behaviour used) to the merged cloud."""
        if self._frames is None:
            raise ValueError("recorder is finished")
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if not len(p):
            return
        self._frames.write(p.astype("<f4").tobytes())
        self._frames.flush()
        if self._fsync:
            os.fsync(self._frames.fileno())
        self.cloud_points += len(p)

    # -- at the end ----------------------------------------------------------------------------------
    def finish(
        self, outcome: str, plots: bool = True, keep_frames: bool = False, **info: Any
    ) -> dict[str, Any]:
        """Close the files, write cloud.ply, shape, plots and summary.json; returns the summary.

        ``outcome``: the mission outcome ("success", "failure", "interrupted", ...); ``info``: more keys
        for run.json. ``keep_frames=False`` deletes the raw cloud_frames.f32 once cloud.ply is written.
        Calling it twice returns the first summary.
        """
        if self.summary is not None:
            return self.summary
        wall = time.monotonic() - self._t0
        self._telemetry.close()
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        merge_cloud(self.run_dir, self.params)
        if not keep_frames:
            (self.run_dir / CLOUD_FRAMES).unlink(missing_ok=True)
        self._info.update(info)
        self._info.update(outcome=outcome, wall_time_s=wall, finished_utc=_utc())
        write_run_info(self.run_dir, self._info)
        self.summary = rebuild_summary(self.run_dir, write=True, plots=plots)
        return self.summary

    @property
    def info(self) -> dict[str, Any]:
        return read_run_info(self.run_dir)

    def __enter__(self) -> RunDirWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if self.summary is not None:
            return
        if exc_type is None:
            self.finish("unknown")
            return
        try:  # the run's own exception matters more than a failure to report it
            self.finish("error")
        except Exception as err:  # pragma: no cover - depends on what broke
            print(f"flie-bt: could not complete the report in {self.run_dir}: {err}", file=sys.stderr)
