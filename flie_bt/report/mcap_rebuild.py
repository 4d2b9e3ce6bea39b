"""Rebuild a run's ``run.mcap`` from its recorded files, for runs made before runs wrote one.

The files are replayed as the mission events they record (flie_bt.report.events) into the same
:class:`~flie_bt.report.mcap_sink.McapSink` a live run uses, so the channels and their meaning are the
same. What the files hold, and so what a rebuilt recording has (docs/recording.md):

- telemetry.csv: every control step — the body pose (``/tf`` world → base), the telemetry row, γ and
  the threshold, the standoff, the flown path, the view poses (the row where ``view_pose`` grows) and
  the next view pose (the commanded pose);
- tree.log: every tree status change, parsed back into nodes (name, status, feedback; the node's class
  is not in the file and is left empty);
- run.json: the runner's messages (at the last step: the file has no times for them) and the faults'
  events (at their times); the outcome;
- cloud.ply and truth.npz: the merged cloud and the structures.

What the files do not hold, and a rebuilt recording lacks: the camera frames (depth, RGB, calibration,
the base → camera transform), each frame's P_c, and the point of interest (only its distance is kept).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from flie_bt.report.events import Message, NodeStatus, RunEnd, RunStart, Step, TreeChange
from flie_bt.report.mcap_sink import MCAP_FILE, McapSink
from flie_bt.report.summary import (
    SUMMARY,
    TELEMETRY,
    TREE_LOG,
    TRUTH,
    read_run_info,
    read_summary,
)
from flie_bt.report.telemetry import COLUMNS, read_telemetry
from flie_bt.report.truth import load_truth

_HEADER = re.compile(r"^--- t=\s*(-?[\d.]+)s tick \d+ \| (\w+) \| (.*)$")
_NODE = re.compile(r"^( *)(\S+) (.+?) \[(.)\](?: -- (.*))?$")
_STATUS = {"o": "SUCCESS", "x": "FAILURE", "-": "INVALID", "*": "RUNNING"}


def parse_tree_log(path: str | Path) -> list[TreeChange]:
    """The tree snapshots of a tree.log (``flie_bt.runner``'s format), one TreeChange each.

    Raises:
        ValueError: a snapshot line that is not a node, naming the file and line.
    """
    changes: list[TreeChange] = []
    header: tuple[float, str, str] | None = None
    lines: list[str] = []
    nodes: list[NodeStatus] = []

    def close() -> None:
        if header is not None:
            t, root_status, tip = header
            changes.append(TreeChange(t, tuple(nodes), tip, root_status, "\n".join(lines)))

    for lineno, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        match = _HEADER.match(line)
        if match:
            close()
            active = match.group(3).split(" | p=")[0]
            header = (float(match.group(1)), match.group(2), active.split(" (")[0])
            lines, nodes = [], []
            continue
        if header is None or not line.strip():
            continue
        node = _NODE.match(line)
        if node is None:
            raise ValueError(f"{path}:{lineno}: not a tree node line: {line!r}")
        indent, _, name, symbol, feedback = node.groups()
        nodes.append(NodeStatus(len(indent) // 4, name, "", _STATUS.get(symbol, symbol), feedback or ""))
        lines.append(line)
    close()
    return changes


def _fault_text(event: dict[str, Any]) -> str:
    detail = f": {event['detail']}" if event.get("detail") else ""
    return f"fault {event['fault']} {event['what']}{detail}"


def _rows(run_dir: Path) -> Iterator[Step]:
    tel = read_telemetry(run_dir / TELEMETRY)
    columns = [tel[name] for name in COLUMNS]
    previous = 0
    for i in range(len(tel)):
        row: dict[str, Any] = {}
        for name, column in zip(COLUMNS, columns, strict=True):
            value = column[i]
            row[name] = None if isinstance(value, float) and math.isnan(value) else value
        count = int(row["view_pose"] or 0)
        yield Step(float(row["t"]), row, None, count > previous)
        previous = count


def rebuild_mcap(run_dir: str | Path, path: str | Path | None = None) -> McapSink:
    """Write ``path`` (default ``RUN_DIR/run.mcap``; it must not exist) from the run's files; returns
    the closed sink (its ``counts`` say what was written).

    Raises:
        FileExistsError: the MCAP file exists (a recording made while flying holds more: keep it).
    """
    run = Path(run_dir)
    out = Path(path) if path is not None else run / MCAP_FILE
    if out.exists():
        raise FileExistsError(f"{out} exists; remove it first to rebuild it from the recorded files")
    info = read_run_info(run)
    truth = load_truth(run / TRUTH) if (run / TRUTH).is_file() else []
    standoff = float(info.get("report_params", {}).get("desired_standoff", 1.0))
    trees = parse_tree_log(run / TREE_LOG) if (run / TREE_LOG).is_file() else []
    faults = [
        Message(float(e["time"]), _fault_text(e), "warning", "fault") for e in info.get("fault_events", [])
    ]
    events: list[tuple[float, int, Any]] = [(s.t, 0, s) for s in _rows(run)]
    events += [(c.t, 1, c) for c in trees] + [(m.t, 2, m) for m in faults]
    events.sort(key=lambda e: (e[0], e[1]))  # stable: rows keep their order
    t_end = events[-1][0] if events else 0.0
    summary = read_summary(run / SUMMARY) if (run / SUMMARY).is_file() else None
    sink = McapSink(out)
    try:
        sink.on_start(RunStart(events[0][0] if events else 0.0, run, info, truth, standoff))
        for _, kind, event in events:
            if kind == 0:
                sink.on_step(event)
            elif kind == 1:
                sink.on_tree(event)
            else:
                sink.on_message(event)
        for text in info.get("messages", []):
            sink.on_message(Message(t_end, str(text), "warning", "runner"))
        outcome = (summary or {}).get("outcome") or str(info.get("outcome", "unknown"))
        sink.on_end(RunEnd(t_end, outcome, run, summary))
    finally:
        sink.close()
    return sink
