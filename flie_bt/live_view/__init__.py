"""What a running mission shows: its tree with statuses, and how far it has got.

The runner talks to a :class:`Display` through three calls: ``snapshot`` when a node's status changed,
``status`` after every other tick, ``close`` at the end (:func:`open_display` builds it). Two faces:

- On a terminal, a :class:`TerminalView` (rich's Live display) redraws in place, at most
  :data:`MAX_RATE` times a second and on every status change (a change inside the rate limit is drawn by
  the next tick past it). Every line is cut to the terminal's width and the layout follows a resize. The
  tree is shown whole when it fits above the status block, else collapsed to the active branch: the path
  from the root to the running leaf with the siblings along it, hidden runs of nodes as ``… N more``
  lines, the farthest first (:func:`layout`). The status block under it has a fixed height (docs/runs.md).
- Anywhere else (a pipe, a log file, CI), and always in ``tree.log``, a :class:`SnapshotLog` appends the
  whole tree after a ``--- t=...`` header at every change, plus a ``... t=...`` progress line every
  :data:`PROGRESS_PERIOD` s of backend time on the console.

Modules: ``log`` (that format), ``layout`` (which nodes fit in how many rows), ``progress`` (what the
status block reads), ``screen`` (the rows as rich Text, cut to the width), ``terminal`` (the Live display).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from typing import IO, Any

import py_trees
from rich.console import Console

from flie_bt.live_view.layout import Node, layout, nodes_of
from flie_bt.live_view.log import PROGRESS_PERIOD, SnapshotLog, render_tree, status_line
from flie_bt.live_view.progress import Progress, read_progress
from flie_bt.live_view.screen import ASCII, UNICODE, Screen, Symbols, to_ascii
from flie_bt.live_view.terminal import MAX_RATE, TerminalView

__all__ = [
    "ASCII",
    "MAX_RATE",
    "PROGRESS_PERIOD",
    "UNICODE",
    "Display",
    "Node",
    "Progress",
    "Screen",
    "SnapshotLog",
    "Symbols",
    "TerminalView",
    "layout",
    "nodes_of",
    "open_display",
    "read_progress",
    "render_tree",
    "status_line",
    "to_ascii",
]

Sink = SnapshotLog | TerminalView


class Display:
    """The run's display: the terminal view or the snapshot log on the console, and ``tree.log``.

    A sink that raises is dropped with a message in ``messages`` (the runner's): a display never stops
    a mission.
    """

    def __init__(self, sinks: Sequence[Sink], messages: list[str] | None = None) -> None:
        self.sinks = list(sinks)
        self.messages = messages if messages is not None else []
        self.snapshots = 0

    def snapshot(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        """A node's status changed."""
        self.snapshots += 1
        self._each(lambda sink: sink.snapshot(tree, backend, ticks))

    def status(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        """Another tick (or a control step of the landing) with the same statuses."""
        self._each(lambda sink: sink.status(tree, backend, ticks))

    def close(self) -> None:
        """The run is over: leave the last screen up."""
        self._each(lambda sink: sink.close())

    def _each(self, call: Callable[[Sink], None]) -> None:
        for sink in list(self.sinks):
            try:
                call(sink)
            except Exception as exc:
                self.sinks.remove(sink)
                self.messages.append(f"display stopped: {type(sink).__name__}: {type(exc).__name__}: {exc}")
                if isinstance(sink, TerminalView):
                    with contextlib.suppress(Exception):
                        sink.live.stop()


def open_display(
    style: str,
    stream: IO[str],
    tty: bool,
    log: IO[str] | None,
    *,
    max_time: float,
    messages: list[str] | None = None,
    console: Console | None = None,
) -> Display:
    """The display for ``--display style`` on ``stream`` (a terminal when ``tty``), plus ``log``.

    ``console`` replaces the one built on ``stream`` (tests give a fixed-size fake terminal);
    ``messages`` is the runner's list: the view shows its last entry and adds its own failures to it.
    """
    messages = messages if messages is not None else []
    sinks: list[Sink] = []
    if log is not None:
        sinks.append(SnapshotLog(log, "ascii", progress=False))
    if style != "none":
        if console is None and tty:
            console = Console(file=stream, force_terminal=True, highlight=False, emoji=False)
        if console is not None and console.is_terminal and not console.is_dumb_terminal:
            sinks.append(TerminalView(console, style, max_time=max_time, messages=messages))
        else:
            sinks.append(SnapshotLog(stream, style, progress=True))
    return Display(sinks, messages)
