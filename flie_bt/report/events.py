"""Mission events: what a run publishes while it flies, for every sink that wants to follow it.

Why one event stream: the files of a run directory (telemetry.csv, the clouds), the MCAP recording and
its live WebSocket view (:mod:`flie_bt.report.mcap_sink`) and any later output (ROS 2) all follow the
same mission. The recorder (:class:`flie_bt.run_record.BlackboardRecorder`) reads the tree and the
backend once per tick and publishes plain values here; a new output is one :class:`MissionSubscriber`,
not a new loop over the tree (docs/recording.md).

Events are plain, frozen values (numpy arrays, strings, the telemetry row as written) so that a
subscriber knows nothing of py_trees or a backend, and so that :mod:`flie_bt.report.mcap_rebuild` can
replay a finished run's files as the same events. Times are the backend's clock (simulated seconds, the
vehicle's clock over MAVLink), never the wall clock.

A subscriber that raises is dropped for the rest of the run and the error kept in
:attr:`MissionEvents.errors` (the recorder writes it to run.json): a full disk under the MCAP must not
stop a flight.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from flie_bt.report.truth import StructureTruth


@dataclass(frozen=True)
class RunStart:
    """The run begins: where it records, what it flies among, the standoff it is judged against."""

    t: float
    run_dir: Path
    info: Mapping[str, Any] = field(default_factory=dict)
    truth: Sequence[StructureTruth] = ()
    desired_standoff: float = 1.0


@dataclass(frozen=True)
class Step:
    """One control step: the telemetry row as written (:data:`flie_bt.report.telemetry.COLUMNS`; a
    missing value is None), the point of interest, and whether this step issued a new inspection view
    pose (the row's ``cmd_*`` columns then hold it)."""

    t: float
    row: Mapping[str, Any]
    poi: np.ndarray | None = None
    view_pose: bool = False


@dataclass(frozen=True)
class Frame:
    """A frame a behaviour asked for: its filtered cloud P_c (world, m) and, when known, the raw
    capture (z-depth in m, RGB), the pinhole matrix and the camera and body poses at capture (4x4,
    world from optical frame and world from body)."""

    t: float
    cloud: np.ndarray
    depth: np.ndarray | None = None
    rgb: np.ndarray | None = None
    K: np.ndarray | None = None
    T_world_optical: np.ndarray | None = None
    T_world_base: np.ndarray | None = None


@dataclass(frozen=True)
class NodeStatus:
    """One node of the tree: its depth below the root, name, class, status and feedback message."""

    depth: int
    name: str
    type: str
    status: str
    feedback: str = ""


@dataclass(frozen=True)
class TreeChange:
    """Some node's status changed: every node now, the active (deepest running) one, the ASCII tree."""

    t: float
    nodes: tuple[NodeStatus, ...]
    tip: str = ""
    root_status: str = ""
    text: str = ""


@dataclass(frozen=True)
class Message:
    """A line worth a log: what the runner or the safety rules did, a fault that fired, the outcome.
    ``level`` is ``info``, ``warning`` or ``error``; ``source`` says who spoke (runner, fault, ...)."""

    t: float
    text: str
    level: str = "info"
    source: str = "runner"


@dataclass(frozen=True)
class RunEnd:
    """The run is over and its report written (``summary`` None when it could not be)."""

    t: float
    outcome: str
    run_dir: Path
    summary: Mapping[str, Any] | None = None


class MissionSubscriber(Protocol):
    """What a sink implements. The calls come in order: one start, then steps, frames, tree changes
    and messages as they happen (times never go back), then one end."""

    def on_start(self, event: RunStart) -> None: ...
    def on_step(self, event: Step) -> None: ...
    def on_frame(self, event: Frame) -> None: ...
    def on_tree(self, event: TreeChange) -> None: ...
    def on_message(self, event: Message) -> None: ...
    def on_end(self, event: RunEnd) -> None: ...


class MissionEvents:
    """Hands each event to every subscriber; one that raises is dropped and its error kept."""

    def __init__(self, subscribers: Sequence[MissionSubscriber] = ()) -> None:
        self.subscribers: list[MissionSubscriber] = list(subscribers)
        self.errors: list[str] = []

    def __bool__(self) -> bool:
        return bool(self.subscribers)

    def _publish(self, what: str, call: Callable[[MissionSubscriber], None]) -> None:
        for sub in list(self.subscribers):
            try:
                call(sub)
            except Exception as exc:
                self.subscribers.remove(sub)
                error = f"{type(sub).__name__} stopped at a {what} event: {type(exc).__name__}: {exc}"
                self.errors.append(error)
                print(f"flie-bt: {error}", file=sys.stderr)

    def start(self, event: RunStart) -> None:
        self._publish("start", lambda sub: sub.on_start(event))

    def step(self, event: Step) -> None:
        self._publish("step", lambda sub: sub.on_step(event))

    def frame(self, event: Frame) -> None:
        self._publish("frame", lambda sub: sub.on_frame(event))

    def tree(self, event: TreeChange) -> None:
        self._publish("tree", lambda sub: sub.on_tree(event))

    def message(self, event: Message) -> None:
        self._publish("message", lambda sub: sub.on_message(event))

    def end(self, event: RunEnd) -> None:
        self._publish("end", lambda sub: sub.on_end(event))
