"""Helpers to unit-test FLIE behaviours (yours included) against the scripted backend.

A :class:`Harness` puts the behaviour (or subtree) under test behind the data gatherers, exactly as in a
mission tree (``Sequence(memory=False)[GatherPose, GatherFrame, your behaviour]``), sets the tree up with
a backend, and ticks it the way ``flie-bt run`` does: ``tick()`` then ``backend.advance(tick_period)``.
Everything is deterministic: the scripted backend has no noise unless asked, and time is simulated.

Example::

    from py_trees.common import Status
    from flie_bt.behaviours import GoTo
    from flie_bt.testing import Harness, scripted_backend

    def test_goto_reaches_the_target():
        backend = scripted_backend(start=(0, 0, 1), flying=True)
        harness = Harness(GoTo(position=(1.0, 0.0, 1.0)), backend)
        harness.tick_until(Status.SUCCESS, max_ticks=100)
        assert harness.get("reference").position[0] == 1.0
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import Status

from flie_bt import keys
from flie_bt.backends.scripted import Box, ScriptedBackend, World
from flie_bt.behaviours.sensing import GatherFrame, GatherPose
from flie_bt.perception.camera import CameraIntrinsics
from flie_bt.platform import Backend
from flie_bt.safety.rules import SafetyParams

__all__ = [
    "Box",
    "Harness",
    "TickRecord",
    "World",
    "box",
    "clean_blackboard",
    "scripted_backend",
]


def clean_blackboard() -> None:
    """Forget every blackboard key, client and the activity stream (py_trees' blackboard is global)."""
    py_trees.blackboard.Blackboard.clear()


def box(center: Sequence[float], size: Sequence[float], yaw: float = 0.0, texture: int = 0) -> Box:
    """A :class:`~flie_bt.backends.scripted.Box` (centre and full size in metres, yaw in radians)."""
    return Box(center=tuple(center), size=tuple(size), yaw=yaw, texture=texture)  # type: ignore[arg-type]


def scripted_backend(
    boxes: Iterable[Box] = (),
    *,
    ground: bool = True,
    start: Sequence[float] = (0.0, 0.0, 0.0),
    start_yaw: float = 0.0,
    flying: bool = False,
    resolution: tuple[int, int] = (320, 200),
    **options: Any,
) -> ScriptedBackend:
    """A :class:`~flie_bt.backends.scripted.ScriptedBackend` with the D455's field of view.

    ``resolution`` (width, height) keeps the camera small and fast; ``options`` go to the backend
    (``max_speed``, ``max_yaw_rate``, ``depth_noise``, ``drift``, ``seed``, ...).
    """
    intrinsics = CameraIntrinsics.from_fov(resolution[0], resolution[1], 86.0, 57.0)
    return ScriptedBackend(
        World(boxes=tuple(boxes), ground=ground),
        intrinsics=intrinsics,
        start=start,
        start_yaw=start_yaw,
        flying=flying,
        **options,
    )


@dataclass(frozen=True)
class TickRecord:
    """What the behaviour under test did on one tick."""

    tick: int
    time: float
    status: Status
    feedback: str


class Harness:
    """Tick a behaviour or subtree like a mission does, and inspect its status and outputs.

    Args:
        behaviour: the behaviour or subtree under test.
        backend: the backend handed to every node's ``setup(backend=...)`` (default: an empty scripted
            world with the vehicle hovering at (0, 0, 1)).
        gather: put GatherPose and GatherFrame in front (False when ``behaviour`` has its own, e.g. a
            whole mission tree).
        frame: parameters for the GatherFrame in front (e.g. ``{"max_range": 2.0}``).
        tick_period: simulated seconds between ticks (the CLI's default is 0.05 s).
        blackboard: initial blackboard values (``{"engaged": True}``; short or absolute keys), written
            after setup.
        clean: clear the global blackboard first (recommended: py_trees' blackboard outlives tests).
        record: keep :attr:`events`, every node's transitions to SUCCESS/FAILURE (for branch tests).
        safety: the mission's ``safety:`` section, as the runner hands it to ``setup`` (GatherFrame's
            stop holds for its ``hold_time``); None: the defaults.
    """

    def __init__(
        self,
        behaviour: py_trees.behaviour.Behaviour,
        backend: Backend | None = None,
        *,
        gather: bool = True,
        frame: Mapping[str, Any] | None = None,
        tick_period: float = 0.05,
        blackboard: Mapping[str, Any] | None = None,
        clean: bool = True,
        record: bool = True,
        safety: SafetyParams | None = None,
    ) -> None:
        if clean:
            py_trees.blackboard.Blackboard.storage.clear()
        self.behaviour = behaviour
        self.backend: Backend = (
            backend if backend is not None else scripted_backend(start=(0, 0, 1), flying=True)
        )
        self.tick_period = float(tick_period)
        if gather:
            self.root: py_trees.behaviour.Behaviour = py_trees.composites.Sequence(
                name="Harness",
                memory=False,
                children=[GatherPose(), GatherFrame(**dict(frame or {})), behaviour],
            )
        else:
            self.root = behaviour
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tree.setup(backend=self.backend, safety=safety if safety is not None else SafetyParams())
        for key, value in (blackboard or {}).items():
            self.set(key, value)
        self.history: list[TickRecord] = []
        self.events: list[tuple[str, Status]] = []
        """(node name, SUCCESS or FAILURE) each time a ticked node ends with a status it did not have on
        its previous tick, in tree order within a tick."""
        self._snapshot: py_trees.visitors.SnapshotVisitor | None = None
        self._last: dict[Any, Status] = {}
        if record:
            self._snapshot = py_trees.visitors.SnapshotVisitor()
            self.tree.visitors.append(self._snapshot)

    # -- ticking ---------------------------------------------------------------------------------------
    @property
    def status(self) -> Status:
        """The status of the behaviour under test after the last tick."""
        return self.behaviour.status

    @property
    def feedback(self) -> str:
        """The feedback message of the behaviour under test."""
        return self.behaviour.feedback_message

    def tick(self, n: int = 1) -> Status:
        """Tick ``n`` times (each followed by ``backend.advance(tick_period)``); the last status."""
        for _ in range(n):
            self.tree.tick()
            self._record()
            self.history.append(
                TickRecord(len(self.history) + 1, self.backend.time(), self.status, self.feedback)
            )
            self.backend.advance(self.tick_period)
        return self.status

    def tick_until(
        self,
        until: Status | Callable[[Harness], bool],
        max_ticks: int = 2000,
    ) -> Status:
        """Tick until the behaviour has status ``until`` (or ``until(harness)`` is true).

        Raises:
            AssertionError: after ``max_ticks``, or when waiting for a status and the behaviour ends
                with a different one (the message shows the feedback and the tree).
        """
        for _ in range(max_ticks):
            self.tick()
            if callable(until) and not isinstance(until, Status):
                if until(self):
                    return self.status
                continue
            if self.status == until:
                return self.status
            if self.status in (Status.SUCCESS, Status.FAILURE):
                raise AssertionError(
                    f"expected {until.name}, got {self.status.name}: {self.feedback}\n{self.ascii()}"
                )
        raise AssertionError(
            f"not done after {max_ticks} ticks ({self.status.name}: {self.feedback})\n{self.ascii()}"
        )

    def run(self, max_ticks: int = 5000) -> Status:
        """Tick until the behaviour is no longer RUNNING and return that status (AssertionError if never)."""
        return self.tick_until(lambda h: h.status not in (Status.RUNNING, Status.INVALID), max_ticks)

    def _record(self) -> None:
        if self._snapshot is None:
            return
        visited = self._snapshot.visited
        for node in self.root.iterate():
            status = visited.get(node.id)
            if status is None:
                continue
            if status in (Status.SUCCESS, Status.FAILURE) and self._last.get(node.id) != status:
                self.events.append((node.name, status))
            self._last[node.id] = status

    def happened(self, name: str, status: Status) -> bool:
        """Did node ``name`` end with ``status`` at some tick?"""
        return (name, status) in self.events

    def happened_in_order(self, *events: tuple[str, Status]) -> bool:
        """Did these (name, status) events happen in this order (others may come between)?"""
        remaining = iter(self.events)
        return all(any(event == wanted for event in remaining) for wanted in events)

    # -- inspecting ------------------------------------------------------------------------------------
    def get(self, key: str, default: Any = ...) -> Any:
        """A blackboard value by absolute (``/flie/poi``) or short (``poi``) name."""
        name = keys.absolute(key)
        if py_trees.blackboard.Blackboard.exists(name):
            return py_trees.blackboard.Blackboard.get(name)
        if default is ...:
            raise KeyError(f"'{name}' is not on the blackboard")
        return default

    def set(self, key: str, value: Any) -> None:
        """Write a blackboard value (absolute or short name), e.g. to preset an input."""
        py_trees.blackboard.Blackboard.set(keys.absolute(key), value)

    def assert_status(self, expected: Status, contains: str = "") -> None:
        """Assert the behaviour's status (and that its feedback contains ``contains``)."""
        assert self.status == expected, f"expected {expected.name}, got {self.status.name}: {self.feedback}"
        assert contains in self.feedback, f"feedback {self.feedback!r} lacks {contains!r}"

    def statuses(self) -> list[Status]:
        """The behaviour's status after each tick so far."""
        return [record.status for record in self.history]

    def ascii(self) -> str:
        """The tree with statuses, as py_trees renders it."""
        return py_trees.display.ascii_tree(self.root, show_status=True)
