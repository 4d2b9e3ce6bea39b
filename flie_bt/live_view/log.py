"""The log format of a run: the whole tree after a ``--- <status line>`` header at every status change.

It is what a piped or logged ``flie-bt run`` prints (with a ``... <status line>`` progress line every
:data:`PROGRESS_PERIOD` s of backend time) and what ``tree.log`` holds (without them).
"""

from __future__ import annotations

import math
from typing import IO, Any

import py_trees

PROGRESS_PERIOD = 10.0  # s of backend time between progress lines when the output is not a terminal


def render_tree(root: py_trees.behaviour.Behaviour, style: str, show_status: bool = False) -> str:
    """The tree as text (``ascii``/``unicode``) or Graphviz (``dot``)."""
    if style == "dot":
        return py_trees.display.dot_tree(root).to_string()
    if style == "unicode":
        return py_trees.display.unicode_tree(root, show_status=show_status)
    return py_trees.display.ascii_tree(root, show_status=show_status)


def status_line(tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> str:
    """One line: backend time, tick, root status, the active behaviour and its feedback, the pose."""
    tip = tree.tip()
    active = tip.name if tip is not None else "-"
    feedback = f" ({tip.feedback_message})" if tip is not None and tip.feedback_message else ""
    where = ""
    try:
        state = backend.state()
        p = state.position
        where = f" | p=({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) yaw={math.degrees(state.yaw):.0f}deg"
    except Exception:
        pass
    line = f"t={backend.time():7.2f}s tick {ticks} | {tree.root.status.value} | {active}{feedback}{where}"
    return line[:200]


class SnapshotLog:
    """The whole tree after a ``--- <status line>`` header at every change, appended to ``stream``."""

    def __init__(self, stream: IO[str], style: str, progress: bool) -> None:
        self.stream = stream
        self.style = "unicode" if style == "unicode" else "ascii"
        self.progress = progress  # also a ``... <status line>`` every PROGRESS_PERIOD s of backend time
        self._last_progress = 0.0

    def snapshot(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        self._last_progress = backend.time()
        text = render_tree(tree.root, self.style, show_status=True)
        self.stream.write(f"--- {status_line(tree, backend, ticks)}\n{text}\n")
        self.stream.flush()  # `tail -f tree.log` follows the run

    def status(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        now = backend.time()
        if self.progress and now - self._last_progress >= PROGRESS_PERIOD:
            self._last_progress = now
            self.stream.write(f"... {status_line(tree, backend, ticks)}\n")
            self.stream.flush()

    def close(self) -> None:
        """Nothing to undo: every write was flushed."""
