"""The campaign's results table: one row per finished run, as JSON lines and CSV.

``results.jsonl`` is appended (and flushed to disk) as each run finishes, so a crash or Ctrl-C loses no
finished run and a restart knows what to skip; ``results.csv`` is the same rows, rewritten in matrix
order. The figures are read from each run's ``summary.json`` and ``run.json`` (flie_bt.report).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

RESULTS_JSONL = "results.jsonl"
RESULTS_CSV = "results.csv"

#: The table's columns, in order.
COLUMNS = (
    "run_id",
    "mission",
    "world",
    "families",
    "seed",
    "fault",
    "outcome",
    "complete",
    "failure_reason",
    "collisions",
    "min_clearance_m",
    "coverage",
    "volume_error",
    "standoff_error_mean_m",
    "sim_time_s",
    "wall_time_s",
    "exit_code",
    "attempts",
    "worker_failures",
    "run_dir",
)
#: Columns that measure the machine, not the mission: left out when two tables are compared.
TIMING_COLUMNS = ("wall_time_s",)
#: Outcomes that are not a result: the run is flown again on restart.
UNFINISHED = ("interrupted", "not started")


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(float(value)) else None


def failure_reason(outcome: str, run_info: Mapping[str, Any]) -> str:
    """Why a run did not complete: the backend's failure (a collision) or the outcome with the runner's
    last message; "" when it completed."""
    if outcome == "complete":
        return ""
    if run_info.get("failure"):
        return str(run_info["failure"])
    messages = [str(m) for m in run_info.get("messages", []) if str(m) not in ("landed",)]
    detail = next((m for m in reversed(messages) if not m.startswith("holding at")), "")
    return f"{outcome}: {detail}" if detail and detail not in outcome else outcome


def row_from_run(run_dir: Path, base: Mapping[str, Any], exit_code: int, wall: float) -> dict[str, Any]:
    """A table row from a finished run directory (``base``: the run's campaign columns)."""
    summary: dict[str, Any] = {}
    info: dict[str, Any] = {}
    for name, target in (("summary.json", summary), ("run.json", info)):
        with contextlib.suppress(OSError, ValueError):  # a run killed before it wrote the file
            target.update(json.loads((run_dir / name).read_text(encoding="utf-8")))
    outcome = str(summary.get("outcome") or info.get("outcome") or ("error" if exit_code else "unknown"))
    return {
        **base,
        "outcome": outcome,
        "complete": outcome == "complete",
        "failure_reason": failure_reason(outcome, info)
        if summary or info
        else f"no run record (exit {exit_code})",
        "collisions": int(summary.get("collisions") or 0),
        "min_clearance_m": _number(summary.get("min_clearance_m")),
        "coverage": _number(summary.get("coverage")),
        "volume_error": _number(summary.get("volume_error")),
        "standoff_error_mean_m": _number(summary.get("standoff_error_mean_m")),
        "sim_time_s": _number(summary.get("sim_time_s")),
        "wall_time_s": round(wall, 2),
        "exit_code": exit_code,
    }


def append_row(path: Path, row: Mapping[str, Any]) -> None:
    """Append one row to results.jsonl and make sure it is on disk."""
    with path.open("a", encoding="utf-8") as f:
        f.write(json.dumps(row, sort_keys=False) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_rows(path: Path) -> dict[str, dict[str, Any]]:
    """The finished rows of results.jsonl by run id (the last row of a run wins; a torn last line,
    from a kill mid-write, is ignored)."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "run_id" in row and row.get("outcome") not in UNFINISHED:
            rows[str(row["run_id"])] = row
    return rows


def write_csv(path: Path, rows: Iterable[Mapping[str, Any]]) -> None:
    """results.csv (written to a temporary file and renamed, so a reader never sees half a table)."""
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", encoding="utf-8", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in COLUMNS})
    os.replace(tmp, path)


def comparable(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows without their timing columns, sorted by run id: equal for two executors."""
    return sorted(
        ({k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows), key=lambda r: r["run_id"]
    )
