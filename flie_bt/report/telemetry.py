"""Telemetry: one CSV row per control step, written so that a killed run still leaves a valid file.

Why CSV: it opens in anything (a spreadsheet, pandas, MATLAB) and survives a SIGKILL well — every row is
written with one ``write`` call and flushed at once, so the file holds every complete row up to the kill;
at most the last line is torn, and :func:`read_telemetry` drops a torn last line instead of failing.

The column set is fixed (:data:`COLUMNS`) and documented in ``docs/report.md``; floats are written with
``repr`` so that reading the file back gives the very numbers that were written (the summary rebuilt
from the files then equals the summary written at the end of the run).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

#: (name, kind, meaning). kind is "float", "int" or "str". Missing values are written empty and read back as
#: NaN (floats), 0 (ints; -1 for ``nmpc_ok``, "no solve") or "" (strings).
COLUMN_SPEC: tuple[tuple[str, str, str], ...] = (
    ("t", "float", "backend (simulation) clock, s"),
    ("wall_t", "float", "wall-clock seconds since the recorder opened"),
    ("cmd_x", "float", "commanded position x (world ENU), m"),
    ("cmd_y", "float", "commanded position y, m"),
    ("cmd_z", "float", "commanded position z, m"),
    ("cmd_yaw", "float", "commanded yaw, rad"),
    ("x", "float", "actual (estimated) position x, m"),
    ("y", "float", "actual position y, m"),
    ("z", "float", "actual position z, m"),
    ("yaw", "float", "actual yaw, rad"),
    ("vx", "float", "velocity x, m/s"),
    ("vy", "float", "velocity y, m/s"),
    ("vz", "float", "velocity z, m/s"),
    ("roll", "float", "roll, rad"),
    ("pitch", "float", "pitch, rad"),
    ("dist_poi", "float", "distance from the MAV to the point of interest, m (empty: no POI)"),
    ("similarity", "float", "similarity of the candidate scored on this step (empty: none scored)"),
    ("threshold", "float", "dynamic similarity threshold"),
    ("revisit", "int", "1 on the step a revisit fired, else 0"),
    ("behaviour", "str", "name of the active (deepest RUNNING) behaviour"),
    ("loop", "int", "running count of inspection loops started"),
    ("view_pose", "int", "running count of inspection view poses issued"),
    ("nmpc_status", "str", "solver status string of the last NMPC solve"),
    ("nmpc_ok", "int", "1 if the last NMPC solve succeeded, 0 if it failed, empty: no solve"),
    ("nmpc_solve_ms", "float", "wall time of the last NMPC solve, ms"),
    ("nmpc_fail_count", "int", "running count of failed NMPC solves (backend counter; empty: unknown)"),
    ("collision", "int", "1 while the vehicle touches a structure (simulation contact), else 0"),
    ("fault", "str", "fault marks active on this step, ';'-separated (e.g. 'drift;dropout'), else empty"),
    ("safety", "str", "safety-layer interventions since the last row ('reroute;stop'), else empty"),
    ("true_x", "float", "ground-truth position x, m (simulation only; empty on a real vehicle)"),
    ("true_y", "float", "ground-truth position y, m"),
    ("true_z", "float", "ground-truth position z, m"),
)
COLUMNS: tuple[str, ...] = tuple(name for name, _, _ in COLUMN_SPEC)
_KIND = {name: kind for name, kind, _ in COLUMN_SPEC}
FLOAT_COLUMNS = tuple(n for n, k, _ in COLUMN_SPEC if k == "float")
INT_COLUMNS = tuple(n for n, k, _ in COLUMN_SPEC if k == "int")
STR_COLUMNS = tuple(n for n, k, _ in COLUMN_SPEC if k == "str")
HEADER = ",".join(COLUMNS)

_FORBIDDEN = str.maketrans({",": ";", "\n": " ", "\r": " ", '"': "'"})


def _format(kind: str, value: Any) -> str:
    if value is None:
        return ""
    if kind == "float":
        x = float(value)
        return "" if math.isnan(x) else repr(x)
    if kind == "int":
        if isinstance(value, float) and math.isnan(value):
            return ""
        return str(int(value))
    return str(value).translate(_FORBIDDEN)


def format_row(row: Mapping[str, Any]) -> str:
    """One CSV line (with newline) for ``row``; unknown keys raise so that typos surface at once."""
    unknown = set(row) - set(COLUMNS)
    if unknown:
        raise KeyError(f"unknown telemetry column(s) {sorted(unknown)}; columns are {list(COLUMNS)}")
    return ",".join(_format(_KIND[c], row.get(c)) for c in COLUMNS) + "\n"


class TelemetryWriter:
    """Append telemetry rows to a CSV file, one flushed ``write`` per row.

    ``fsync=True`` also forces each row to disk (survives a power cut, not only a killed process; costs
    a syscall per row, so it is off by default: a SIGKILL does not lose data the kernel already holds).
    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], fsync: bool = False) -> None:
        self.path = Path(path)
        self._fsync = fsync
        self._file: IO[str] | None = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._file.write(HEADER + "\n")
        self._file.flush()
        self.rows = 0

    def write(self, **row: Any) -> None:
        """Write one row; missing columns are left empty. Keyword names are :data:`COLUMNS`."""
        self.write_row(row)

    def write_row(self, row: Mapping[str, Any]) -> None:
        """Write one row given as a mapping column -> value."""
        if self._file is None:
            raise ValueError("TelemetryWriter is closed")
        self._file.write(format_row(row))
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self.rows += 1

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    @property
    def closed(self) -> bool:
        return self._file is None

    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class Telemetry:
    """Telemetry read back as columns: floats and ints as numpy arrays, strings as lists.

    ``torn`` is True when the last line of the file was incomplete (the writer was killed mid-row) and
    was dropped.
    """

    columns: dict[str, Any]
    torn: bool = False

    def __len__(self) -> int:
        return len(self.columns["t"])

    def __getitem__(self, name: str) -> Any:
        return self.columns[name]

    def position(self) -> np.ndarray:
        """(N,3) actual positions."""
        return np.column_stack([self.columns["x"], self.columns["y"], self.columns["z"]])

    def true_position(self) -> np.ndarray:
        """(N,3) ground-truth positions where the run recorded them, the estimate elsewhere: what the
        vehicle really flew, for clearance and path length (the estimate drifts under a pose fault)."""
        truth = np.column_stack([self.columns["true_x"], self.columns["true_y"], self.columns["true_z"]])
        known = np.all(np.isfinite(truth), axis=1)
        return np.where(known[:, None], truth, self.position())

    def commanded(self) -> np.ndarray:
        """(N,3) commanded positions (NaN where none was commanded)."""
        return np.column_stack([self.columns["cmd_x"], self.columns["cmd_y"], self.columns["cmd_z"]])


_INT_MISSING = {"nmpc_ok": -1}


def missing_value(name: str) -> Any:
    """What an empty cell of column ``name`` reads back as: NaN, 0 (-1 for ``nmpc_ok``) or ""."""
    return _parse(name, _KIND[name], "")


def _parse(name: str, kind: str, text: str) -> Any:
    if kind == "float":
        return float(text) if text else math.nan
    if kind == "int":
        return int(text) if text else _INT_MISSING.get(name, 0)
    return text


def read_telemetry(path: str | os.PathLike[str]) -> Telemetry:
    """Read a telemetry CSV, tolerating a torn last line.

    A line is complete when it ends with a newline and has the header's number of fields; an incomplete
    *last* line is dropped (``torn=True``); an empty file or a torn header reads as no rows, torn.
    A malformed line elsewhere raises ``ValueError`` naming the line, since that is corruption, not a
    kill. Columns absent from an older header read as missing.
    """
    data = Path(path).read_bytes()
    text = data.decode("utf-8", errors="replace")
    lines = text.split("\n")
    # After the final newline, split leaves "" (complete file) or a torn fragment.
    tail = lines.pop()
    torn = tail != ""
    if not lines:  # killed before the header reached the disk: no rows, not an error
        lines = [HEADER]
        torn = torn or not data
    header = lines[0].split(",")
    rows: list[list[str]] = []
    for lineno, line in enumerate(lines[1:], start=2):
        fields = line.split(",")
        if len(fields) != len(header):
            raise ValueError(f"{path}:{lineno}: {len(fields)} fields, header has {len(header)}")
        rows.append(fields)
    cols: dict[str, Any] = {}
    for name in COLUMNS:
        kind = _KIND[name]
        if name in header:
            j = header.index(name)
            try:
                values = [_parse(name, kind, r[j]) for r in rows]
            except ValueError as err:
                raise ValueError(f"{path}: column {name!r}: {err}") from err
        else:
            values = [_parse(name, kind, "")] * len(rows)
        if kind == "float":
            cols[name] = np.asarray(values, dtype=float)
        elif kind == "int":
            cols[name] = np.asarray(values, dtype=np.int64)
        else:
            cols[name] = values
    return Telemetry(cols, torn=torn)
