"""The live view (flie_bt.live_view) on a fake terminal, and the feedback of the shipped behaviours.

The fake terminal is a rich Console of a fixed size writing to a StringIO, whose output is fed to pyte
(a VT100 emulator): what pyte's screen shows is what a person would see, stale lines included.
"""

from __future__ import annotations

import io
import re

import numpy as np
import py_trees
import pyte
import pytest
from py_trees.common import Status
from rich.console import Console

from flie_bt import mission_run, runner
from flie_bt.behaviours import formatting
from flie_bt.live_view import ASCII, Node, Screen, TerminalView, layout, nodes_of, open_display
from flie_bt.planning.inspection import ViewPose
from flie_bt.trees import load_mission, load_mission_text

BOX = "{center: [3.0, 0.0, 1.0], size: [1.0, 1.0, 2.0], texture: 3}"


def flie_mission(boxes: str = BOX):
    text = (
        "backend:\n  type: scripted\n  tick_period: 0.1\n  start_yaw: 3.14159\n"
        f"  boxes: [{boxes}]\n"
        "include: [flie]\n"
        "tree: FlieMission\n"
    )
    mission = load_mission_text(text, "scenario.yaml")
    return mission, mission_run.make_backend(mission_run.backend_config(mission))


class Clock:
    """Wall time for the view, advanced by hand: every call is a tick of ``step`` seconds."""

    def __init__(self, step: float) -> None:
        self.now = 0.0
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


class Terminal:
    """A fake terminal: a rich Console of ``width`` x ``height`` and pyte showing what it wrote."""

    def __init__(self, width: int, height: int) -> None:
        self.out = io.StringIO()
        self.console = Console(
            file=self.out, width=width, height=height, force_terminal=True, color_system="standard"
        )
        self.screen = pyte.Screen(width, height)
        self.screen.set_mode(pyte.modes.LNM)  # a tty turns "\n" into CR LF
        self.stream = pyte.Stream(self.screen)
        self._fed = 0

    def resize(self, width: int, height: int) -> None:
        self.console.size = (width, height)
        self.screen.resize(height, width)

    def rows(self) -> list[str]:
        """The screen's rows as they stand now (trailing blanks dropped)."""
        text = self.out.getvalue()
        self.stream.feed(text[self._fed :])
        self._fed = len(text)
        return [row.rstrip() for row in self.screen.display]


def fly_with_view(terminal: Terminal, style: str, *, max_ticks: int = 3000, resize_at: int = 0, check=None):
    """Tick the FLIE mission as the runner does; the clock says 0.06 s a tick: the view draws every 4th."""
    py_trees.blackboard.Blackboard.storage.clear()
    mission, backend = flie_mission()
    tree = mission.behaviour_tree()
    tree.setup(backend=backend)
    view = TerminalView(terminal.console, style, max_time=600.0, messages=["landed"], clock=Clock(0.06))
    last = None
    ticks = 0
    while ticks < max_ticks:
        tree.tick()
        ticks += 1
        signature = tuple((n.id, n.status) for n in tree.root.iterate())
        drawn = view.draws
        if signature != last:
            view.snapshot(tree, backend, ticks)
            last = signature
        else:
            view.status(tree, backend, ticks)
        if check is not None and view.draws > drawn:
            check(tree, view)
        if ticks == resize_at:
            terminal.resize(60, 20)
        if tree.root.status != Status.RUNNING:
            break
        backend.advance(0.1)
    view.close()
    tree.shutdown()
    return tree, view, ticks


def frame_checker(terminal: Terminal, seen: dict[str, int]):
    """Checks of every drawn frame against what the fake terminal shows."""

    def check(tree, view):
        size = terminal.console.size
        lines = view.screen.lines(size.width, size.height)
        assert all(line.cell_len <= size.width for line in lines)  # every line cut to the width
        rows = terminal.rows()
        shown = [line.plain.rstrip() for line in lines]
        assert rows[: len(shown)] == shown  # the screen is exactly the frame just drawn ...
        assert all(not row for row in rows[len(shown) :])  # ... and nothing stale under it
        assert shown[-1].startswith("runner  landed")  # the status block closes the frame
        tip = tree.tip()
        if tip is not None and tip.status == Status.RUNNING and not tip.children:
            assert any(f"--> {tip.name} [*]" in row for row in rows), rows  # the running leaf
        collapsed = any(row.strip().startswith(("... ", "… ")) and row.endswith(" more") for row in rows)
        seen["collapsed" if collapsed else "whole"] += 1

    return check


@pytest.mark.parametrize(("width", "height", "style"), [(80, 24, "ascii"), (200, 60, "unicode")])
def test_the_screen_fits_the_terminal_shows_the_running_leaf_and_holds_its_place(width, height, style):
    terminal = Terminal(width, height)
    seen = {"collapsed": 0, "whole": 0}
    tree, view, ticks = fly_with_view(terminal, style, check=frame_checker(terminal, seen))
    assert tree.root.status == Status.SUCCESS
    assert ticks / 4 <= view.draws <= ticks / 4 + 2  # at most 5 Hz, and the last frame
    if height == 24:  # 29 nodes and 7 status lines do not fit in 24 rows
        assert seen["collapsed"] > 0 and seen["whole"] == 0
    else:
        assert seen["whole"] > 0 and seen["collapsed"] == 0
    rows = terminal.rows()  # the last frame stays whole, the cursor on the row under it
    assert rows[0].startswith(("{-} FlieMission", "[-] FlieMission"))
    assert rows[terminal.screen.cursor.y - 1].startswith("runner") and not rows[terminal.screen.cursor.y]
    text = "\n".join(rows)
    assert text.isascii() == (style == "ascii")
    assert ("[o]" if style == "ascii" else "[✓]") in text


def test_a_resized_terminal_gets_a_new_layout_and_no_stale_lines():
    terminal = Terminal(80, 24)
    seen = {"collapsed": 0, "whole": 0}
    fly_with_view(terminal, "ascii", max_ticks=200, resize_at=100, check=frame_checker(terminal, seen))
    rows = terminal.rows()
    assert len(rows) == 20 and all(len(row) <= 60 for row in rows)
    assert seen["collapsed"] > 0


def test_a_status_update_redraws_in_place_without_adding_a_line():
    terminal = Terminal(80, 24)
    py_trees.blackboard.Blackboard.storage.clear()
    mission, backend = flie_mission()
    tree = mission.behaviour_tree()
    tree.setup(backend=backend)
    view = TerminalView(terminal.console, "unicode", max_time=600.0, clock=Clock(1.0))
    tree.tick()
    view.snapshot(tree, backend, 1)
    first = terminal.rows()
    height = sum(1 for row in first if row)
    for tick in range(2, 30):
        backend.advance(0.1)
        view.status(tree, backend, tick)  # time passes, statuses as they were
        rows = terminal.rows()
        assert sum(1 for row in rows if row) == height
        assert terminal.screen.cursor.y == height - 1
    assert rows != first  # the clock and the tick count moved on, in place
    assert any("tick 29" in row for row in rows) and not any("tick 1 " in row for row in rows)
    view.close()
    tree.shutdown()


def test_redraws_are_bounded_to_five_a_second():
    terminal = Terminal(80, 24)
    py_trees.blackboard.Blackboard.storage.clear()
    mission, backend = flie_mission()
    tree = mission.behaviour_tree()
    tree.setup(backend=backend)
    view = TerminalView(terminal.console, "ascii", max_time=600.0, clock=Clock(0.01))  # 100 ticks/s
    for tick in range(1, 201):  # 2 s of wall time, a status change at every tick
        tree.tick()
        view.snapshot(tree, backend, tick)
        backend.advance(0.1)
    assert 9 <= view.draws <= 11  # 5 Hz over 2 s
    view.close()
    assert view.draws <= 12
    tree.shutdown()


def node(depth, parent, name, status=Status.INVALID, kind="behaviour"):
    return Node(depth, kind, name, status, "", parent)


def test_layout_collapses_to_the_active_branch_with_counts_of_what_is_hidden():
    # root(0) -> a(1) [a1(2), a2(3)], b(4) [b1(5) [b11(6), b12(7)], b2(8)], c(9)
    nodes = [
        node(0, -1, "root", Status.RUNNING, "sequence_with_memory"),
        node(1, 0, "a", Status.SUCCESS, "sequence_with_memory"),
        node(2, 1, "a1", Status.SUCCESS),
        node(2, 1, "a2", Status.SUCCESS),
        node(1, 0, "b", Status.RUNNING, "sequence_with_memory"),
        node(2, 4, "b1", Status.RUNNING, "sequence_with_memory"),
        node(3, 5, "b11", Status.SUCCESS),
        node(3, 5, "b12", Status.RUNNING),
        node(2, 4, "b2"),
        node(1, 0, "c"),
    ]
    tip = 7
    assert layout(nodes, tip, 10) == list(range(10))  # the whole tree when it fits
    assert layout(nodes, tip, 9) == [0, 1, (2, 2), 4, 5, 6, 7, 8, 9]  # a's children: one line
    for height in range(1, 10):
        rows = layout(nodes, tip, height)
        assert len(rows) <= height and tip in rows
    assert layout(nodes, tip, 7) == [0, (1, 3), 4, 5, 6, 7, (1, 2)]  # the branch, the rest counted
    assert layout(nodes, tip, 2) == [7, (1, 2)]
    assert layout(nodes, tip, 0) == []


def test_nodes_of_gives_the_pre_order_and_the_tip():
    root = py_trees.composites.Sequence("root", memory=True)
    a, b = py_trees.behaviours.Success("a"), py_trees.behaviours.Running("b")
    root.add_children([a, b])
    tree = py_trees.trees.BehaviourTree(root)
    tree.tick()
    nodes, tip = nodes_of(root, tree.tip())
    assert [n.name for n in nodes] == ["root", "a", "b"] and tip == 2
    lines = Screen(ASCII, ascii_only=True)
    lines.update(nodes, tip, progress=None)  # type: ignore[arg-type]
    expected = ["{-} root [*]", "    --> a [o] -- success", "    --> b [*] -- running"]
    assert [t.plain for t in lines.lines(30, 10)] == expected
    assert lines.lines(10, 10)[0].plain == "{-} roo..."  # cut to the width, marked
    assert [t.plain for t in lines.lines(30, 2)] == ["... 2 more", expected[2]]  # too short: the tip stays


def test_without_a_terminal_the_log_format_is_the_snapshot_per_change():
    py_trees.blackboard.Blackboard.storage.clear()
    mission, backend = flie_mission()
    tree = mission.behaviour_tree()
    tree.setup(backend=backend)
    out, log = io.StringIO(), io.StringIO()
    display = open_display("ascii", out, False, log, max_time=600.0)
    tree.tick()
    display.snapshot(tree, backend, 1)
    for tick in range(2, 210):
        backend.advance(0.1)
        display.status(tree, backend, tick)
    display.close()
    text = out.getvalue()
    assert text.startswith("--- t=") and "\x1b[" not in text
    assert text.count("... t=") == 2  # a progress line every 10 s of backend time
    assert log.getvalue().count("--- t=") == 1 and "... t=" not in log.getvalue()
    tree.shutdown()


def test_a_failing_display_is_dropped_with_a_message_not_the_mission():
    class Broken(Console):
        def print(self, *args, **kwargs):
            raise OSError("terminal gone")

    messages: list[str] = []
    py_trees.blackboard.Blackboard.storage.clear()
    mission, backend = flie_mission()
    tree = mission.behaviour_tree()
    tree.setup(backend=backend)
    console = Broken(file=io.StringIO(), width=80, height=24, force_terminal=True)
    display = open_display(
        "ascii", io.StringIO(), True, None, max_time=60.0, messages=messages, console=console
    )
    tree.tick()
    display.snapshot(tree, backend, 1)
    display.status(tree, backend, 2)
    display.close()
    assert display.sinks == [] and messages and "terminal gone" in messages[0]
    tree.shutdown()


# ------------------------------------------------------------------------------------------ the feedback
REPR = re.compile(r"array\(|<[\w.]+ object|ViewPose\(|VehicleState\(")


class Feedback:
    """A recorder that keeps every distinct feedback message of every node."""

    def __init__(self) -> None:
        self.messages: dict[str, set[str]] = {}

    def start(self, mission, backend, tree) -> None:
        pass

    def on_tick(self, tree, backend) -> None:
        for n in tree.root.iterate():
            if n.feedback_message:
                self.messages.setdefault(n.name, set()).add(n.feedback_message)

    def finish(self, outcome, interrupted, messages=()) -> None:
        pass


def test_the_shipped_behaviours_feedback_has_no_reprs():
    mission, backend = flie_mission()
    feedback = Feedback()
    result = runner.run_mission(mission, backend, display="none", recorder=feedback, max_time=2000.0)
    assert result.outcome == "complete"
    assert {"Inspect", "SceneRecog", "ExploreE2", "TargetFound", "Approach", "Land"} <= set(feedback.messages)
    target = sorted(feedback.messages["TargetFound"])
    assert any(m.startswith("/flie/explore/target != none: holds, is (") for m in target), target
    for name, messages in feedback.messages.items():
        for message in messages:
            assert not REPR.search(message), (name, message)
            assert len(message) <= 120, (name, message)


def test_values_read_as_people_write_them():
    pose = ViewPose(position=np.array([1.11936756, -0.04076237, 0.96171268]), yaw=-0.03639946797530314)
    assert formatting.value(pose) == "(1.12, -0.04, 0.96) yaw -2°"
    assert formatting.value(np.zeros((480, 848))) == "480x848 array"
    assert formatting.value(np.array([0.5, 1.0])) == "[0.5, 1]"
    assert formatting.value(None) == "none" and formatting.value(Status.RUNNING) == "RUNNING"
    assert formatting.value(list(range(10))) == "10 items"
    assert formatting.value(object()) == "object"
    assert formatting.degrees(np.pi / 2) == "90°" and formatting.degrees(-0.004) == "0°"


def test_the_shipped_mission_tree_collapses_in_a_small_terminal():
    mission = load_mission("missions/single_structure.yaml")
    root = mission.root
    nodes, _ = nodes_of(root)
    inspect = next(i for i, n in enumerate(nodes) if n.name == "Inspect")
    rows = layout(nodes, inspect, 24 - 7)
    assert len(nodes) == 32 and len(rows) <= 17 and inspect in rows
    names = {nodes[r].name for r in rows if isinstance(r, int)}
    assert {"SingleStructure", "Mission", "FLIE", "Inspection", "InspectionStep", "SceneRecog"} <= names
