"""What the live view costs a run: one redraw of the single_structure tree and status block, timed.

The tree is the shipped mission's (27 nodes), its statuses set as mid-inspection (the running leaf
Inspect); the console is a fixed-size terminal writing to a StringIO. The baseline, timed in the same run,
is one snapshot in the log format (py_trees' ASCII tree and the status line), which the view replaces on a
terminal. At the view's 5 Hz a redraw of ``t`` ms costs ``5 t`` ms of CPU a second.

Usage: python benchmarks/live_view.py [--draws 500]
Prints one JSON line per terminal size.
"""

from __future__ import annotations

import argparse
import io
import json
import time
from pathlib import Path

import py_trees
from py_trees.common import Status
from rich.console import Console

from flie_bt.backends.scripted import ScriptedBackend, World
from flie_bt.live_view import MAX_RATE, SnapshotLog, TerminalView
from flie_bt.trees import load_mission

ROOT = Path(__file__).resolve().parents[1]


def mid_inspection(tree: py_trees.trees.BehaviourTree) -> None:
    """Statuses as during an inspection: every ancestor of Inspect RUNNING, what came before SUCCESS."""
    inspect = next(n for n in tree.root.iterate() if n.name == "Inspect")
    for node in tree.root.iterate():
        node.status = Status.INVALID
    node = inspect
    node.feedback_message = "step 12, level 0: poi at 1.00 m, next (1.20, -0.40, 1.00) yaw 35°"
    while node is not None:
        node.status = Status.RUNNING
        parent = node.parent
        if parent is not None:
            parent.current_child = node
            for sibling in parent.children[: parent.children.index(node)]:
                sibling.status = Status.SUCCESS
        node = parent


def time_per_call(call, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        call()
    return (time.perf_counter() - start) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=500)
    args = parser.parse_args()
    tree = load_mission(ROOT / "missions" / "single_structure.yaml").behaviour_tree()
    mid_inspection(tree)
    backend = ScriptedBackend(World(boxes=()))
    for width, height in ((80, 24), (200, 60)):
        console = Console(file=io.StringIO(), width=width, height=height, force_terminal=True)
        view = TerminalView(console, "ascii", max_time=1200.0, clock=iter(range(10**9)).__next__)
        draw = time_per_call(lambda view=view: view.status(tree, backend, 1), args.draws)
        view.close()
        log = SnapshotLog(io.StringIO(), "ascii", progress=False)
        snapshot = time_per_call(lambda log=log: log.snapshot(tree, backend, 1), args.draws)
        print(
            json.dumps(
                {
                    "terminal": f"{width}x{height}",
                    "redraw_ms": round(draw * 1e3, 3),
                    "log_snapshot_ms": round(snapshot * 1e3, 3),
                    "ratio_redraw_to_snapshot": round(draw / snapshot, 2),
                    "cpu_share_at_max_rate": round(draw * MAX_RATE, 4),
                }
            )
        )


if __name__ == "__main__":
    main()
