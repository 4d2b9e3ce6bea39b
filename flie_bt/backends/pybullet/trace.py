"""Ground-truth trace of a simulated mission, for end-to-end tests and the mission benchmark.

:class:`MissionTrace` is a run recorder (``start`` / ``on_tick`` / ``finish``, the hook of
``flie_bt.runner.run_mission``) that keeps, per tree tick, what the report's telemetry cannot know: the
*true* vehicle position (``PybulletBackend.true_state``), the distance from it to the world's blocks,
and which behaviour was active. It reads the blackboard as an observer and the tree by duck typing
(``tree.tip()``, ``node.iterate()``), so it imports neither py_trees nor a behaviour.

Why here and not in ``report``: the tests must judge the run against the world itself (a collision
the pose estimate hides, clearance to a block the camera never saw), and only the backend has both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flie_bt.backends.pybullet.world import World

_STORAGE: dict[str, Any] | None = None


def _blackboard() -> dict[str, Any]:
    """py_trees' blackboard storage (imported lazily: this module must not need py_trees to load)."""
    global _STORAGE
    if _STORAGE is None:
        import py_trees

        _STORAGE = py_trees.blackboard.Blackboard.storage
    return _STORAGE


def world_boxes(world: World) -> tuple[np.ndarray, list[str]]:
    """(K, 7) boxes [centre, size, yaw] of every structure block, and the structure name of each."""
    rows, names = [], []
    for structure in world.structures:
        for box in structure.boxes:
            rows.append([*np.asarray(box.center, float), *np.asarray(box.size, float), float(box.yaw)])
            names.append(structure.name)
    return np.asarray(rows, dtype=float).reshape(-1, 7), names


def box_distances(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, K) signed distance of each point to each box (negative inside)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.empty((len(p), len(boxes)))
    for k, (cx, cy, cz, sx, sy, sz, yaw) in enumerate(boxes):
        c, s = math.cos(yaw), math.sin(yaw)
        local = p - (cx, cy, cz)
        lx = c * local[:, 0] + s * local[:, 1]
        ly = -s * local[:, 0] + c * local[:, 1]
        q = np.abs(np.stack([lx, ly, local[:, 2]], axis=1)) - np.array([sx, sy, sz]) / 2.0
        out[:, k] = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    return out


@dataclass
class MissionTrace:
    """Per-tick ground truth and tree activity of one run (a recorder for ``run_mission``).

    Attributes filled by the run (one entry per tick unless said otherwise): ``t`` (s), ``true_position``
    (m), ``clearance`` (m, to the nearest block: the vehicle's centre), ``nearest`` (that block's
    structure), ``behaviour`` (class name of the tree's tip), ``level`` (``/flie/inspection/level``),
    ``dist_poi`` (m, estimated position to ``/flie/poi``, NaN when none), ``revisits`` (times a scene
    result reported a revisit), ``events`` (``(t, node name, status)`` whenever a node under
    ``watch`` ends), ``outcome``.
    """

    watch: Sequence[str] = ("ExploreE1", "ExploreE2", "ExploreE3", "Inspect", "GoTo", "ReturnToBase")
    t: list[float] = field(default_factory=list)
    true_position: list[np.ndarray] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)
    nearest: list[str] = field(default_factory=list)
    behaviour: list[str] = field(default_factory=list)
    level: list[int] = field(default_factory=list)
    dist_poi: list[float] = field(default_factory=list)
    poi: list[np.ndarray | None] = field(default_factory=list)
    revisits: int = 0
    events: list[tuple[float, str, str, str]] = field(default_factory=list)
    outcome: str = ""
    wall_s: float = 0.0
    tick_wall_s: list[float] = field(default_factory=list)

    def start(self, mission: Any, backend: Any, tree: Any) -> None:
        """Keep the world's boxes and the nodes to watch."""
        self.backend = backend
        self.boxes, self.box_structure = world_boxes(backend.world)
        self.nodes = [n for n in tree.root.iterate() if type(n).__name__ in self.watch]
        self._status = {id(n): n.status for n in self.nodes}
        self._scene_seq = -1
        self._wall0 = time.perf_counter()

    def on_tick(self, tree: Any, backend: Any) -> None:
        """Record one tick."""
        bb = _blackboard()
        truth = backend.true_state()
        t = float(backend.time())
        self.t.append(t)
        self.true_position.append(np.asarray(truth.position, dtype=float).copy())
        if len(self.boxes):
            d = box_distances(truth.position, self.boxes)[0]
            k = int(np.argmin(d))
            self.clearance.append(float(d[k]))
            self.nearest.append(self.box_structure[k])
        tip = tree.tip()
        self.behaviour.append(type(tip).__name__ if tip is not None else "")
        self.level.append(int(bb.get("/flie/inspection/level", 0) or 0))
        poi = bb.get("/flie/poi")
        self.poi.append(None if poi is None else np.asarray(poi, dtype=float).copy())
        est = backend.state().position
        self.dist_poi.append(float(np.linalg.norm(np.asarray(poi) - est)) if poi is not None else math.nan)
        seq = bb.get("/flie/scene/seq", -1)
        scene = bb.get("/flie/scene/result")
        if seq != self._scene_seq and scene is not None and getattr(scene, "revisit", False):
            self.revisits += 1
        self._scene_seq = seq
        for node in self.nodes:
            status = node.status
            if status != self._status[id(node)]:
                self._status[id(node)] = status
                if status.name in ("SUCCESS", "FAILURE"):
                    self.events.append((t, type(node).__name__, node.name, status.name))

    def finish(self, outcome: str, interrupted: bool, messages: Sequence[str] = ()) -> None:
        """Note the outcome and the wall time."""
        self.outcome = outcome
        self.wall_s = time.perf_counter() - self._wall0

    # ------------------------------------------------------------------ derived figures
    def min_clearance(self) -> float:
        """Smallest distance (m) from the true vehicle centre to any block over the run."""
        return float(min(self.clearance)) if self.clearance else math.nan

    def inspecting(self) -> np.ndarray:
        """Mask of the ticks whose active behaviour is Inspect."""
        return np.array([b == "Inspect" for b in self.behaviour], dtype=bool)

    def standoff_error(self, d_safety: float) -> float:
        """Mean |‖p_poi − p‖ − d_safety| over the Inspect ticks (the report's definition)."""
        d = np.asarray(self.dist_poi)[self.inspecting()]
        d = d[np.isfinite(d)]
        return float(np.mean(np.abs(d - d_safety))) if len(d) else math.nan

    def true_standoff_error(self, d_safety: float) -> float:
        """Mean |distance from the true position to the nearest block − d_safety| over the Inspect ticks."""
        c = np.asarray(self.clearance)[self.inspecting()]
        return float(np.mean(np.abs(c - d_safety))) if len(c) else math.nan

    def inspected_structures(self, d_safety: float, tolerance: float = 0.25) -> dict[str, int]:
        """Inspect ticks per structure while within ``tolerance`` of the standoff from it."""
        counts: dict[str, int] = {}
        for inspecting, c, name in zip(self.inspecting(), self.clearance, self.nearest, strict=True):
            if inspecting and abs(c - d_safety) <= tolerance:
                counts[name] = counts.get(name, 0) + 1
        return counts

    def sequence(self) -> list[str]:
        """The active behaviours in order, repeats collapsed (``TakeOff, ExploreE2, GoTo, Inspect, ...``)."""
        out: list[str] = []
        for b in self.behaviour:
            if not out or out[-1] != b:
                out.append(b)
        return out

    def ended(self, cls: str, status: str = "SUCCESS") -> list[float]:
        """Times at which a watched node of class ``cls`` ended with ``status``."""
        return [t for t, c, _, s in self.events if c == cls and s == status]
