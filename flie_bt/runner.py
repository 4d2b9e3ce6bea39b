"""The run loop: tick a mission's tree on a backend until it ends, and end every run safely.

:func:`run_mission` is what ``flie-bt run`` calls and what a test or a notebook calls directly: it takes a
loaded mission, a backend and an optional *recorder* (anything with ``start``/``on_tick``/``finish``, the
hook through which a run's telemetry, clouds and reports are saved: flie_bt.run_record). However the run
ends — the tree finishes, the mission time limit, a ``safety:`` rule (flie_bt.safety), Ctrl-C/SIGTERM, an
exception — a vehicle still in the air is held (for the mission's ``safety.hold_time``) and landed before
the recorder saves (docs/runs.md).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol, runtime_checkable

import py_trees
from py_trees.common import Status

from flie_bt.keys import OUTCOME, SAFETY_INTERVENTIONS
from flie_bt.live_view import open_display
from flie_bt.safety import Facts, FencedBackend, SafeBackend, SafetyMonitor, SafetyParams
from flie_bt.safety.stop import land_now
from flie_bt.trees.loader import Mission

EXIT_OK = 0
EXIT_FAILED = 1

OUTCOME_KEY = OUTCOME.name  # "/flie/outcome", written by Land ('complete') and GatherPose (failures)


class RunObserver(Protocol):
    """What the runner tells at the start, after every tick and at the end: the hook a recorder implements
    (telemetry, clouds, reports: issue 5; the ROS 2 mission outputs)."""

    def start(self, mission: Mission, backend: Any, tree: py_trees.trees.BehaviourTree) -> None:
        """Called once, after ``tree.setup``."""

    def on_tick(self, tree: py_trees.trees.BehaviourTree, backend: Any) -> None:
        """Called after every tick (before ``backend.advance``), and after every control step of the
        hold-and-land that follows a stop from outside (the tree then has no active behaviour)."""

    def finish(self, outcome: str, interrupted: bool, messages: Sequence[str] = ()) -> None:
        """Called once at the end (also after Ctrl-C): save what was recorded. ``messages``: what the
        runner did and why (the time limit, a safety rule, the hold and landing), in order."""


@runtime_checkable
class MessageListener(Protocol):
    """A recorder that takes the runner's lines as they happen (to log them at their mission time)."""

    def on_message(self, text: str) -> None: ...


class _Messages(list):  # type: ignore[type-arg]
    """The runner's lines; each one added is also handed to a listening recorder (errors ignored)."""

    def __init__(self, listener: MessageListener | None) -> None:
        super().__init__()
        self._listener = listener

    def append(self, text: str) -> None:
        super().append(text)
        if self._listener is not None:
            with contextlib.suppress(Exception):
                self._listener.on_message(text)


@dataclass
class RunResult:
    """How a run ended."""

    status: Status
    outcome: str
    exit_code: int
    ticks: int
    time: float
    interrupted: bool = False
    snapshots: int = 0
    messages: list[str] = field(default_factory=list)


def mission_outcome(root: py_trees.behaviour.Behaviour) -> str:
    """The mission outcome: the blackboard's ``/flie/outcome`` when set, else from the root status."""
    outcome = py_trees.blackboard.Blackboard.storage.get(OUTCOME_KEY)
    if isinstance(outcome, str) and outcome:
        return outcome
    if root.status == Status.SUCCESS:
        return "complete"
    if root.status == Status.FAILURE:
        return "failed"
    return "incomplete"


def _signature(nodes: list[py_trees.behaviour.Behaviour]) -> tuple[tuple[Any, Status], ...]:
    return tuple((node.id, node.status) for node in nodes)


def _stop_tree(tree: py_trees.trees.BehaviourTree) -> Status:
    """Stop the tree from outside: running behaviours terminate (``tree.interrupt()`` alone only ends
    a ``tick_tock``). Returns the root's status before the stop."""
    status = tree.root.status
    tree.interrupt()
    tree.root.stop(Status.INVALID)
    return status


def _airborne(backend: Any) -> bool:
    """True when the vehicle is off the ground (or on its way up or down)."""
    from flie_bt.platform import FlightState

    try:
        state = backend.state().flight_state
    except Exception:  # a vehicle that cannot say is treated as flying: the safe stop reports why
        return True
    return state in (FlightState.TAKING_OFF, FlightState.FLYING, FlightState.LANDING)


def _intervention_sink(messages: list[str]) -> Callable[[Any], None]:
    """The safety layer's ``on_intervention``: each one a runner message (run.json, the live view, the
    recording) and the running count on the blackboard (``SAFETY_INTERVENTIONS``), for the tree."""
    board = py_trees.blackboard.Client(name="SafetyLayer")
    board.register_key(key=SAFETY_INTERVENTIONS.name, access=py_trees.common.Access.WRITE)
    board.set(SAFETY_INTERVENTIONS.name, 0)

    def on_intervention(event: Any) -> None:
        messages.append(str(event))
        board.set(SAFETY_INTERVENTIONS.name, board.get(SAFETY_INTERVENTIONS.name) + 1)

    return on_intervention


def run_mission(
    mission: Mission,
    backend: Any,
    *,
    display: str = "ascii",
    stream: IO[str] | None = None,
    tty: bool | None = None,
    tree_log: Path | None = None,
    recorder: RunObserver | None = None,
    tick_period: float | None = None,
    max_time: float | None = None,
    realtime: bool = False,
) -> RunResult:
    """Tick the mission's tree on ``backend`` until the root is not RUNNING.

    Loop: ``tree.setup(backend=backend, safety=params)``; then ``tree.tick()``,
    ``backend.advance(tick_period)`` until done. The tree is rendered whenever a node's status changes
    (and written to ``tree_log``). Ctrl-C interrupts the tree (running behaviours terminate), holds for
    ``safety.hold_time``, lands, and lets the recorder save. So do the mission time limit and the
    ``safety:`` rules (geofence, controller watchdog: flie_bt.safety), and a tree that ends with the
    vehicle still in the air is followed by the same hold and landing.
    """
    stream = stream if stream is not None else sys.stdout
    tty = tty if tty is not None else stream.isatty()
    tick_period = float(tick_period or mission.backend.get("tick_period", 0.05))
    max_time = float(max_time if max_time is not None else mission.backend.get("max_time", 3600.0))
    py_trees.blackboard.Blackboard.storage.clear()
    tree = mission.behaviour_tree()
    safety = SafetyMonitor(SafetyParams(**mission.safety))
    messages: list[str] = _Messages(recorder if isinstance(recorder, MessageListener) else None)
    tree_backend: Any = backend
    if safety.params.seen_space:  # the seen-space layer (it checks the geofence too)
        tree_backend = SafeBackend(backend, safety.params, safety, _intervention_sink(messages))
    elif safety.fence is not None:
        tree_backend = FencedBackend(backend, safety)
    status = Status.INVALID
    start_time = backend.time()
    log = tree_log.open("w", encoding="utf-8") if tree_log is not None else None
    view = open_display(display, stream, tty, log, max_time=max_time, messages=messages)

    def record() -> None:  # a telemetry row for a control step of the safe stop (no tick)
        view.status(tree, backend, ticks)  # the landing stays on the screen
        if recorder is not None and started:
            recorder.on_tick(tree, tree_backend)

    def land() -> None:  # the one stop: hold for the mission's safety.hold_time, then land
        hold = safety.params.hold_time
        land_now(tree_backend, tick_period, messages, on_step=record, raw=backend, hold_time=hold)

    ticks = 0
    interrupted = False
    timed_out = False
    started = False
    stopped: Status | None = None  # the root's status when the run was stopped from outside
    try:
        tree.setup(backend=tree_backend, safety=safety.params)  # GatherFrame's stop holds as long
        if recorder is not None:
            recorder.start(mission, tree_backend, tree)
        started = True
        start_time = backend.time()
        last = None
        nodes = list(tree.root.iterate())  # a tree's shape does not change while it runs: walk it once
        try:
            while True:
                wall = time.monotonic()
                tree.tick()
                ticks += 1
                if recorder is not None:
                    recorder.on_tick(tree, tree_backend)
                signature = _signature(nodes)
                if signature != last:
                    view.snapshot(tree, backend, ticks)
                    last = signature
                else:
                    view.status(tree, backend, ticks)
                violation = safety.check(Facts.of_state(backend.state(), backend.time()))
                if violation is not None:
                    messages.append(f"safety: {violation.outcome}")
                    stopped = _stop_tree(tree)
                    land()
                    break
                if tree.root.status != Status.RUNNING:
                    if _airborne(backend):
                        ended = tree.root.status.value
                        messages.append(f"the tree ended ({ended}) with the vehicle in the air")
                        land()
                    break
                if backend.time() - start_time >= max_time:
                    timed_out = True
                    messages.append(f"mission time limit {max_time:g} s reached")
                    stopped = _stop_tree(tree)
                    land()
                    break
                tree_backend.advance(tick_period)  # the safety layer's guard runs in its advance
                if realtime:
                    time.sleep(max(0.0, tick_period - (time.monotonic() - wall)))
        except KeyboardInterrupt:
            interrupted = True
            messages.append("interrupted")
            try:
                stopped = _stop_tree(tree)
                land()
            except KeyboardInterrupt:  # a second Ctrl-C: stop waiting for the landing, still save
                messages.append("interrupted again: landing not awaited")
        except Exception as exc:  # a behaviour (or the backend) broke mid-run: stop safely, save, re-raise
            messages.append(f"error: {type(exc).__name__}: {exc}")
            with contextlib.suppress(Exception):
                _stop_tree(tree)
            with contextlib.suppress(Exception, KeyboardInterrupt):
                land()
            if recorder is not None and started:
                _finish_recorder(recorder, "error", False, messages)
            raise
        status = stopped if stopped is not None else tree.root.status
        if interrupted:
            outcome = "interrupted"
        elif safety.violation is not None:
            outcome = safety.violation.outcome
        else:
            outcome = "timeout" if timed_out else mission_outcome(tree.root)
        if recorder is not None:
            _finish_recorder(recorder, outcome, interrupted, messages)
    finally:
        view.close()
        if log is not None:
            log.close()
        tree.shutdown()
    done = outcome == "complete" and not interrupted and not timed_out
    return RunResult(
        status=status,
        outcome=outcome,
        exit_code=EXIT_OK if done else EXIT_FAILED,
        ticks=ticks,
        time=backend.time() - start_time,
        interrupted=interrupted,
        snapshots=view.snapshots,
        messages=messages,
    )


def _finish_recorder(recorder: RunObserver, outcome: str, interrupted: bool, messages: list[str]) -> None:
    """Let the recorder save. What it recorded stays on disk whatever happens here, so a failure (or a
    second Ctrl-C) while it derives the report is a message, not the end of the run's result."""
    try:
        recorder.finish(outcome, interrupted, tuple(messages))
    except KeyboardInterrupt:
        messages.append("interrupted while saving the report: run `flie-bt report RUN_DIR` to finish it")
    except Exception as exc:
        messages.append(
            f"the report could not be completed ({type(exc).__name__}: {exc}); "
            "run `flie-bt report RUN_DIR` to retry"
        )
