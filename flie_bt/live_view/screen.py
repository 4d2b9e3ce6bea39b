"""The live view's screen: the tree's rows and the status block as rich Text, cut to the terminal."""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass

from py_trees.common import Status
from rich.console import Console, ConsoleOptions, RenderResult
from rich.segment import Segment
from rich.text import Text

from flie_bt.live_view.layout import Node, Row, layout
from flie_bt.live_view.progress import Progress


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
