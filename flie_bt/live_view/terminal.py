"""The live view on a terminal: rich's Live display, redrawn in place at a bounded rate."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import py_trees
from rich.console import Console
from rich.live import Live

from flie_bt.live_view.layout import nodes_of
from flie_bt.live_view.progress import read_progress
from flie_bt.live_view.screen import ASCII, UNICODE, Screen

MAX_RATE = 5.0  # redraws a second, at most


class TerminalView:
    """The tree and a status block, redrawn in place on a terminal (rich's Live display)."""

    def __init__(
        self,
        console: Console,
        style: str,
        *,
        max_time: float,
        messages: Sequence[str] = (),
        clock: Callable[[], float] = time.monotonic,
        max_rate: float = MAX_RATE,
    ) -> None:
        self.console = console
        self.max_time = max_time
        self.messages = messages  # the runner's list, read at every draw
        self.clock = clock
        self.period = 1.0 / max_rate
        ascii_only = style != "unicode"
        self.screen = Screen(ASCII if ascii_only else UNICODE, ascii_only)
        self.live = Live(self.screen, console=console, auto_refresh=False, transient=False)
        self.draws = 0
        self._last_draw: float | None = None
        self._last: tuple[py_trees.trees.BehaviourTree, Any, int] | None = None  # the latest call's
        self._start: tuple[float, float] | None = None  # (backend time, wall time) of the first call
        self._size = console.size

    def snapshot(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        self.status(tree, backend, ticks)  # a change inside the rate limit waits for the next tick past it

    def status(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int) -> None:
        now = self.clock()
        if self._start is None:
            self._start = (backend.time(), now)
        self._last = (tree, backend, ticks)
        if self._last_draw is None or now - self._last_draw >= self.period:
            self._draw(tree, backend, ticks, now)

    def close(self) -> None:
        """Draw the last state and leave it on the screen, the cursor below it."""
        self.screen.reserve = 1  # the last frame stays whole with the cursor under it
        if self._last is not None:
            self._draw(*self._last, self.clock())
        if self.live.is_started:
            self.live.stop()

    def _draw(self, tree: py_trees.trees.BehaviourTree, backend: Any, ticks: int, now: float) -> None:
        assert self._start is not None
        nodes, tip = nodes_of(tree.root, tree.tip())
        progress = read_progress(
            tree,
            backend,
            ticks,
            sim=backend.time() - self._start[0],
            wall=now - self._start[1],
            limit=self.max_time,
            messages=self.messages,
        )
        self.screen.update(nodes, tip, progress)
        size = self.console.size
        if size != self._size and self.live.is_started:  # a resize may rewrap old lines: start afresh
            self.console.clear()
        self._size = size
        if not self.live.is_started:
            self.live.start()
        self.live.refresh()
        self.draws += 1
        self._last_draw = now
