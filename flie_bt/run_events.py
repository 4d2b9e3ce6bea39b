"""The mission events of a run, read off the tree and the backend (flie_bt.report.events).

:class:`flie_bt.run_record.BlackboardRecorder` owns one :class:`RunEvents`: after writing each telemetry
row it hands over the row, the point of interest and the new frame, and this module adds what only the
tree and the backend know — a tree status change (compared like the runner's display: any node's
status), the faults the backend's injector fired since the last tick, the camera and body poses of a
capture — and publishes them to the subscribers (the MCAP sink). Nothing here writes a file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from flie_bt.faults import FaultInjector
from flie_bt.perception.camera import rotation_rpy
from flie_bt.report.events import (
    Frame,
    Message,
    MissionEvents,
    MissionSubscriber,
    NodeStatus,
    RunEnd,
    RunStart,
    Step,
    TreeChange,
)


def tree_nodes(root: py_trees.behaviour.Behaviour) -> tuple[NodeStatus, ...]:
    """Every node, depth-first from the root (parents before children), with status and feedback."""
    nodes: list[NodeStatus] = []

    def walk(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        nodes.append(
            NodeStatus(depth, node.name, type(node).__name__, node.status.value, node.feedback_message or "")
        )
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return tuple(nodes)


def body_pose(state: Any) -> np.ndarray:
    """The 4x4 world-from-body pose of a VehicleState (ZYX Euler angles, ENU/FLU)."""
    t = np.eye(4)
    t[:3, :3] = rotation_rpy(float(state.roll), float(state.pitch), float(state.yaw))
    t[:3, 3] = np.asarray(state.position, dtype=float)
    return t


class RunEvents:
    """Publishes one run's events to ``subscribers``; a no-op without any."""

    def __init__(self, subscribers: Sequence[MissionSubscriber] = ()) -> None:
        self.hub = MissionEvents(subscribers)
        self._signature: tuple[Any, ...] | None = None
        self._nodes: list[py_trees.behaviour.Behaviour] | None = None
        self._faults_seen = 0
        self._t = 0.0

    def start(
        self, run_dir: Path, info: dict[str, Any], truth: Sequence[Any], standoff: float, t: float
    ) -> None:
        self._t = t
        self.hub.start(RunStart(t, Path(run_dir), info, tuple(truth), standoff))

    def tick(
        self,
        tree: py_trees.trees.BehaviourTree,
        backend: Any,
        row: dict[str, Any],
        poi: Any,
        view_pose: bool,
    ) -> None:
        """The step's row, then a tree change and newly fired faults (at the row's time)."""
        if not self.hub:
            return
        t = self._t = float(row["t"])
        self.hub.step(Step(t, row, None if poi is None else np.asarray(poi, dtype=float), view_pose))
        if self._nodes is None:  # a tree's shape does not change while it runs: walk it once
            self._nodes = list(tree.root.iterate())
        signature = tuple(node.status for node in self._nodes)
        if signature != self._signature:
            self._signature = signature
            tip = tree.tip()
            text = py_trees.display.ascii_tree(tree.root, show_status=True)
            self.hub.tree(
                TreeChange(t, tree_nodes(tree.root), tip.name if tip else "", tree.root.status.value, text)
            )
        injector = getattr(backend, "fault_injector", None)  # as BlackboardRecorder reads it
        if isinstance(injector, FaultInjector) and len(injector.events) > self._faults_seen:
            for event in injector.events[self._faults_seen :]:
                detail = f": {event.detail}" if event.detail else ""
                text = f"fault {event.fault} {event.what}{detail}"
                self.hub.message(Message(float(event.time), text, "warning", "fault"))
            self._faults_seen = len(injector.events)

    def frame(self, t: float, cloud: np.ndarray, raw: Any, capture: Any) -> None:
        """A gathered frame: P_c and, when the blackboard holds them, the raw frame and its capture pose."""
        if not self.hub:
            return
        if raw is None:
            self.hub.frame(Frame(t, np.asarray(cloud, dtype=float)))
            return
        k = raw.intrinsics
        matrix = np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
        base = body_pose(capture) if capture is not None else None
        self.hub.frame(
            Frame(float(raw.stamp), np.asarray(cloud, dtype=float), raw.depth, raw.rendered_rgb, matrix,
                  np.asarray(raw.T_world_optical, dtype=float), base)
        )  # fmt: skip

    def message(self, text: str, level: str = "info", source: str = "runner") -> None:
        """A line of what the runner did, at the time of the last step."""
        self.hub.message(Message(self._t, text, level, source))

    def end(self, outcome: str, run_dir: Path, summary: dict[str, Any] | None) -> None:
        self.hub.end(RunEnd(self._t, outcome, Path(run_dir), summary))
