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
"""

from __future__ import annotations

import contextlib
import math
import time
import unicodedata
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO, Any

import py_trees
from py_trees.common import Status
from rich.console import Console, ConsoleOptions, RenderResult
from rich.live import Live
from rich.segment import Segment
from rich.text import Text

from flie_bt.behaviours import keys

PROGRESS_PERIOD = 10.0  # s of backend time between progress lines when the output is not a terminal
MAX_RATE = 5.0  # redraws a second on a terminal, at most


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


# ------------------------------------------------------------------------------------------------ the tree
@dataclass(frozen=True)
class Node:
    """One tree node as the live view draws it (a copy: the view never holds the tree between draws)."""

    depth: int
    kind: str  # "sequence_with_memory", ..., "behaviour": the keys of py_trees' display symbols
    name: str
    status: Status
    feedback: str
    parent: int  # index of the parent in the pre-order list, -1 for the root


Row = int | tuple[int, int]  # a node's index, or (depth, n): a line standing for n hidden nodes


def nodes_of(
    root: py_trees.behaviour.Behaviour, tip: py_trees.behaviour.Behaviour | None = None
) -> tuple[list[Node], int]:
    """The tree in pre-order (the order of py_trees' text display), and the index of ``tip`` in it (0
    when it is None or not in the tree)."""
    out: list[Node] = []
    found = 0

    def visit(node: py_trees.behaviour.Behaviour, depth: int, parent: int) -> None:
        nonlocal found
        index = len(out)
        if node is tip:
            found = index
        message = node.feedback_message.replace("\n", " ") if node.feedback_message else ""
        out.append(Node(depth, _kind(node), node.name.replace("\n", " "), node.status, message, parent))
        for child in node.children:
            visit(child, depth + 1, index)

    visit(root, 0, -1)
    return out, found


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    if isinstance(node, py_trees.composites.Parallel):
        return "parallel"
    if isinstance(node, py_trees.decorators.Decorator):
        return "decorator"
    if isinstance(node, py_trees.composites.Sequence):
        return "sequence_with_memory" if node.memory else "sequence_without_memory"
    if isinstance(node, py_trees.composites.Selector):
        return "selector_with_memory" if node.memory else "selector_without_memory"
    return "behaviour"


def layout(nodes: Sequence[Node], tip: int, height: int) -> list[Row]:
    """The rows to draw in ``height`` lines: every node when they fit, else fewer, the tip always kept.

    Nodes are hidden in batches, from the least to the most relevant to the tip (the running leaf):
    the children of composites off its path (one composite at a time, the deepest and farthest first),
    then siblings of its ancestors (shallowest first), then its own siblings (farthest first), then its
    ancestors (root first). A run of hidden
    nodes takes one ``… N more`` line; a run of one is drawn as the node itself (it costs the same).
    """
    if height <= 0 or not nodes:
        return []
    visible = [True] * len(nodes)
    rows = _rows(nodes, visible)
    for batch in _hiding_order(nodes, tip):
        if len(rows) <= height:
            return rows
        for index in batch:
            visible[index] = False
        rows = _rows(nodes, visible)
    if len(rows) <= height:
        return rows
    at = rows.index(tip)  # what is left: the tip between at most two elision lines
    start = max(0, min(at, len(rows) - height))
    return rows[start : start + height]


def _rows(nodes: Sequence[Node], visible: Sequence[bool]) -> list[Row]:
    rows: list[Row] = []
    run: list[int] = []

    def close_run() -> None:
        if len(run) == 1:
            rows.append(run[0])
        elif run:
            rows.append((min(nodes[i].depth for i in run), len(run)))
        run.clear()

    for index, shown in enumerate(visible):
        if shown:
            close_run()
            rows.append(index)
        else:
            run.append(index)
    close_run()
    return rows


def _hiding_order(nodes: Sequence[Node], tip: int) -> list[list[int]]:
    path: list[int] = []
    at = tip
    while at >= 0:
        path.append(at)
        at = nodes[at].parent
    on_path = set(path)
    tip_parent = nodes[tip].parent
    along = {i for i, n in enumerate(nodes) if n.parent in on_path}  # children of the path's nodes
    batches: list[list[int]] = []
    children: dict[int, list[int]] = {}
    for i, n in enumerate(nodes):
        children.setdefault(n.parent, []).append(i)

    def below(i: int) -> list[int]:
        return [d for c in children.get(i, []) for d in (c, *below(c))]

    # composites off the path fold up one at a time, the deepest first, then the farthest from the tip
    folds = [i for i in range(len(nodes)) if i not in on_path and i in children]
    for i in sorted(folds, key=lambda i: (-nodes[i].depth, -abs(i - tip))):
        batches.append(below(i))
    uncles = [i for i in along if i not in on_path and nodes[i].parent != tip_parent]
    for depth in sorted({nodes[i].depth for i in uncles}):
        batches.append([i for i in uncles if nodes[i].depth == depth])
    siblings = [i for i in along if i not in on_path and nodes[i].parent == tip_parent]
    batches.extend([i] for i in sorted(siblings, key=lambda i: -abs(i - tip)))
    batches.extend([i] for i in reversed(path[1:]))
    return batches


# ------------------------------------------------------------------------------------------- the progress
@dataclass(frozen=True)
class Progress:
    """What the status block says, read from the tree, the backend, the blackboard and the runner."""

    sim: float  # s of backend time since the first tick
    limit: float  # s, the mission time limit
    wall: float  # s of wall time since the first tick
    ticks: int
    root: str  # the root's status
    active: str
    feedback: str
    structures: int  # finished
    level: int
    loop_views: int  # view poses of the current loop (level)
    views: int  # view poses of the current structure, every level
    phase: str  # the last exploration policy, '' before any
    scene: tuple[float, float, bool] | None  # (similarity, threshold, revisit) of the last scored frame
    safety: int  # safety interventions so far
    message: str  # the runner's last message ('' while there is none)


def _read(key: keys.Key, default: Any = None) -> Any:
    return py_trees.blackboard.Blackboard.storage.get(key.name, default)


def _count(value: Any) -> int:
    """An int, the length of a list, or 0 for anything else (a key another layer may not write yet)."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int | float) and math.isfinite(value):
        return int(value)
    try:
        return len(value)
    except TypeError:
        return 0


def read_progress(
    tree: py_trees.trees.BehaviourTree,
    backend: Any,
    ticks: int,
    *,
    sim: float,
    wall: float,
    limit: float,
    messages: Sequence[str],
) -> Progress:
    """The :class:`Progress` now; blackboard keys not written yet count as zero."""
    tip = tree.tip()
    scene = _read(keys.SCENE)
    score = None
    if scene is not None and hasattr(scene, "similarity"):
        score = (float(scene.similarity), float(scene.threshold), bool(getattr(scene, "revisit", False)))
    return Progress(
        sim=sim,
        limit=limit,
        wall=wall,
        ticks=ticks,
        root=tree.root.status.value,
        active=tip.name if tip is not None else "-",
        feedback=(tip.feedback_message or "").replace("\n", " ") if tip is not None else "",
        structures=_count(_read(keys.STRUCTURES, 0)),
        level=_count(_read(keys.INSPECTION_LEVEL, 0)),
        loop_views=_count(_read(keys.INSPECTION_LEVEL_POIS, ())),
        views=_count(_read(keys.INSPECTION_POIS, ())),
        phase=str(_read(keys.PHASE, "") or ""),
        scene=score,
        safety=_count(_read(keys.SAFETY_INTERVENTIONS, 0)),
        message=messages[-1] if messages else "",
    )


# ---------------------------------------------------------------------------------------------- the screen
@dataclass(frozen=True)
class Symbols:
    """The characters of one display style."""

    status: dict[Status, str]
    rule: str
    more: str
    bar: tuple[str, str]  # done, to do
    dot: str  # between the status block's fields
    times: str


KINDS = {  # py_trees' own composite and leaf symbols (the same in its ascii and unicode displays)
    "sequence_with_memory": "{-}",
    "selector_with_memory": "{o}",
    "sequence_without_memory": "[-]",
    "selector_without_memory": "[o]",
    "parallel": "/_/",
    "decorator": "-^-",
    "behaviour": "-->",
}
STATUS_STYLE = {
    Status.SUCCESS: "green",
    Status.FAILURE: "red",
    Status.INVALID: "yellow",
    Status.RUNNING: "blue",
}
ASCII = Symbols(
    status={Status.SUCCESS: "o", Status.FAILURE: "x", Status.INVALID: "-", Status.RUNNING: "*"},
    rule="-",
    more="...",
    bar=("#", "."),
    dot=" | ",
    times="x",
)
UNICODE = Symbols(
    status={Status.SUCCESS: "✓", Status.FAILURE: "✕", Status.INVALID: "-", Status.RUNNING: "*"},
    rule="─",
    more="…",
    bar=("█", "░"),
    dot=" · ",
    times="×",
)
_ASCII_WORDS = {"°": "deg", "…": "...", "×": "x", "γ": "g", "·": "|", "—": "-", "–": "-"}


def to_ascii(text: str) -> str:
    """``text`` with ASCII characters only (degrees as 'deg', accents dropped, anything else '?')."""
    if text.isascii():
        return text
    out = []
    for char in text:
        if char.isascii():
            out.append(char)
        elif char in _ASCII_WORDS:
            out.append(_ASCII_WORDS[char])
        else:
            plain = unicodedata.normalize("NFKD", char).encode("ascii", "ignore").decode()
            out.append(plain or "?")
    return "".join(out)


class Screen:
    """The live view's renderable: laid out again at every render, for the console's size then."""

    def __init__(self, symbols: Symbols, ascii_only: bool) -> None:
        self.symbols = symbols
        self.ascii_only = ascii_only
        self.nodes: list[Node] = []
        self.tip = 0
        self.progress: Progress | None = None
        self.reserve = 0  # rows kept free below the frame (1 for the cursor once the run is over)

    def update(self, nodes: list[Node], tip: int, progress: Progress) -> None:
        self.nodes, self.tip, self.progress = nodes, tip, progress

    def lines(self, width: int, height: int) -> list[Text]:
        """The screen as lines, none wider than ``width``, at most ``height`` of them."""
        block = self._status_block(width) if self.progress is not None else []
        rows = layout(self.nodes, self.tip, height - len(block))
        tree = [self._row(row) for row in rows]
        return [self._cut(line, width) for line in (tree + block)[: max(height, 0)]]

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        lines = self.lines(options.max_width, options.size.height - self.reserve)
        for number, line in enumerate(lines):  # already cut to the width: no wrapping to work out
            yield from line.render(console)
            if number < len(lines) - 1:
                yield Segment.line()

    def _text(self, text: str, style: str = "") -> Text:
        return Text(to_ascii(text) if self.ascii_only else text, style=style)

    def _row(self, row: Row) -> Text:
        if isinstance(row, tuple):
            depth, count = row
            return self._text(f"{'    ' * depth}{self.symbols.more} {count} more", "dim")
        node = self.nodes[row]
        bold = "bold" if row == self.tip else ""
        line = self._text(f"{'    ' * node.depth}{KINDS[node.kind]} {node.name} [", bold)
        line.append(self.symbols.status[node.status], style=f"{STATUS_STYLE[node.status]} {bold}".strip())
        line.append_text(self._text("]" + (f" -- {node.feedback}" if node.feedback else ""), bold))
        return line

    def _status_block(self, width: int) -> list[Text]:
        p = self.progress
        assert p is not None
        s = self.symbols
        fraction = min(max(p.sim / p.limit, 0.0), 1.0) if p.limit > 0 else 0.0
        clock = f"sim     {p.sim:7.1f} s of {p.limit:g} s ["
        bar_width = min(max(width - len(clock) - 6, 5), 40)
        done = round(fraction * bar_width)
        sim = self._text(clock)
        sim.append(s.bar[0] * done, style="cyan")
        sim.append(s.bar[1] * (bar_width - done), style="dim")
        sim.append(f"] {100 * fraction:3.0f}%")
        rate = f"{p.sim / p.wall:.1f}{s.times} real time" if p.wall > 0 else "- real time"
        wall = self._text(f"wall    {p.wall:7.1f} s{s.dot}{rate}{s.dot}tick {p.ticks}{s.dot}tree {p.root}")
        now = self._text("now     ")
        now.append_text(self._text(p.active, "bold"))
        if p.feedback:
            now.append_text(self._text(f": {p.feedback}"))
        phase = f"{s.dot}explored {p.phase}" if p.phase else ""
        counts = self._text(
            f"inspect structures done {p.structures}{s.dot}level {p.level}"
            f"{s.dot}views: loop {p.loop_views}, structure {p.views}{phase}"
        )
        if p.scene is None:
            score = "scene   -"
        else:
            similarity, threshold, revisit = p.scene
            score = f"scene   {similarity:.3f} vs threshold {threshold:.3f}" + (" REVISIT" if revisit else "")
        scene = self._text(f"{score}{s.dot}safety interventions {p.safety}")
        runner = self._text(f"runner  {p.message or '-'}", "yellow" if p.message else "dim")
        return [self._text(s.rule * width, "dim"), sim, wall, now, counts, scene, runner]

    def _cut(self, line: Text, width: int) -> Text:
        line.no_wrap = True
        line.overflow = "crop"
        if line.cell_len > width:
            more = self.symbols.more if line.plain.strip(self.symbols.rule) else ""
            line.truncate(max(width - len(more), 0))
            line.append(more, style="dim")
        return line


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
