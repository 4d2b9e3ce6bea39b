"""The run recorder behind ``flie-bt run``: reads the tree and the backend, feeds :mod:`flie_bt.report`.

Why an adapter of its own: :mod:`flie_bt.report` is pure (no py_trees, no backend) so that a run directory
can be judged anywhere, and :mod:`flie_bt.runner` only drives the tick loop. This module is the one place that
knows both sides: it implements the runner's ``RunObserver`` hook (``start`` / ``on_tick`` / ``finish``)
and turns each tick into one :meth:`~flie_bt.report.run_dir.RunDirWriter.step` row plus, when a new
frame was gathered, one :meth:`~flie_bt.report.run_dir.RunDirWriter.add_cloud` call.

It reads the blackboard through its own py_trees :class:`~py_trees.blackboard.Client` with READ access
to the documented keys (:mod:`flie_bt.keys`), never writing. The behaviours publish no loop or
view-pose counters, so they are derived here (see :class:`BlackboardRecorder`). From the backend it uses
the :class:`~flie_bt.platform.Backend` protocol plus four optional, structural extras declared
below (:class:`NmpcTelemetry`, :class:`TrueStateSource`, :class:`FailureReport`,
:class:`WorldTruthSource`): a backend that has the attributes gets the richer telemetry, one that has not
gets empty columns. ``PybulletBackend`` has all four; ``ScriptedBackend`` its true state and a world of
boxes.

Timing: the CLI calls :meth:`on_tick` after ``tree.tick()`` and before ``backend.advance()``, so a row at
backend time t holds the state the tree saw at t, the reference the tick just sent, and the NMPC solves
of the control steps that led to t (those of the previous ``advance``).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import py_trees
from py_trees.common import Access

from flie_bt import keys
from flie_bt.faults import FaultInjector
from flie_bt.platform import FlightState
from flie_bt.report.events import MissionSubscriber
from flie_bt.report.run_dir import RunDirWriter
from flie_bt.report.summary import ReportParams
from flie_bt.report.truth import StructureTruth, box_truth, truth_from_world
from flie_bt.run_events import RunEvents

#: The keys the recorder reads (READ access, never written).
READ_KEYS: tuple[keys.Key, ...] = (
    keys.REFERENCE,
    keys.POI,
    keys.SCENE,
    keys.SCENE_SEQ,
    keys.FRAME_SEQ,
    keys.CLOUD,
    keys.INSPECTION_LEVEL,
    keys.STRUCTURES,
    keys.FRAME,
    keys.CAPTURE_POSE,
)

_MISSING = object()


# ---------------------------------------------------------------------------------- optional extras
class NmpcStats(Protocol):
    """The controller counters a backend keeps (``PybulletBackend.stats``)."""

    nmpc_solve_times: list[float]  # s, one per solve, appended
    nmpc_failures: int  # solves that returned ok=False


@runtime_checkable
class NmpcTelemetry(Protocol):
    """A backend that runs the NMPC itself and shows it: the last result and the running counters."""

    last_nmpc: Any  # NmpcResult | None: ok, solve_time_s, status
    stats: NmpcStats


@runtime_checkable
class TrueStateSource(Protocol):
    """A simulator that knows where the vehicle really is (the estimate may drift: a pose fault)."""

    def true_state(self) -> Any: ...  # VehicleState


@runtime_checkable
class FailureReport(Protocol):
    """A backend that says why the flight failed (``'collision with structure ...'``)."""

    failure: str | None


@runtime_checkable
class SafetyMarks(Protocol):
    """The safety layer (flie_bt.safety.SafeBackend): its interventions since the last row, its map's cost."""

    def take_marks(self) -> list[str]: ...

    def map_report(self) -> dict[str, Any]: ...


@runtime_checkable
class WorldTruthSource(Protocol):
    """A simulator that knows its world, so the run can be judged against the ground truth."""

    world: Any


@runtime_checkable
class _StructuresWorld(Protocol):  # flie_bt.backends.pybullet.world.World
    structures: Sequence[Any]


@runtime_checkable
class _BoxWorld(Protocol):  # flie_bt.backends.scripted.World
    boxes: Sequence[Any]


def world_truth(backend: object) -> list[StructureTruth]:
    """The ground truth of the backend's world; ``[]`` when it has none (a real vehicle)."""
    if not isinstance(backend, WorldTruthSource):
        return []
    world = backend.world
    if isinstance(world, _StructuresWorld):
        return truth_from_world(world)
    if isinstance(world, _BoxWorld):  # each box is a structure standing where it stands
        return [
            box_truth(f"box{i}", box.center, box.size, float(box.yaw)) for i, box in enumerate(world.boxes)
        ]
    return []


def desired_standoff(root: py_trees.behaviour.Behaviour, parameters: Mapping[str, Any]) -> float:
    """d_safety the standoff is judged against: the first ``Inspect`` node's, else the mission's, else 1 m."""
    from flie_bt.behaviours.inspect import Inspect

    for node in root.iterate():
        if isinstance(node, Inspect):
            return float(node.params.d_safety)
    return float(parameters.get("d_safety", 1.0))


# -------------------------------------------------------------------------------------- the recorder
class BlackboardRecorder:
    """Records a run into ``run_dir`` (a ``RunObserver`` of the runner): telemetry rows, clouds, the report.

    Derived counters (the behaviours publish none): a *loop* starts whenever ``Inspect`` is active with a
    (structures finished, inspection level) pair not seen before — a level climb or a new structure,
    not a re-engagement of the same loop after E1; a *view pose* is every new reference object written
    while ``Inspect`` is active (Inspect sends one reference per planned pose).

    ``remappings`` maps documented key names to the names the mission remapped them to (as behaviours
    take them). ``info`` goes to run.json. ``plots=False`` skips the PNGs at the end (faster tests).
    ``subscribers`` follow the mission events (flie_bt.report.events: the MCAP sink); ``on_message``
    passes the runner's lines to them as they happen.
    """

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        info: Mapping[str, Any] | None = None,
        *,
        remappings: Mapping[str, str] | None = None,
        params: ReportParams | None = None,
        plots: bool = True,
        fsync: bool = False,
        subscribers: Sequence[MissionSubscriber] = (),
    ) -> None:
        self.run_dir = Path(run_dir)
        self.events = RunEvents(subscribers)
        self.info = dict(info or {})
        self.remappings = {keys.absolute(k): v for k, v in (remappings or {}).items()}
        self.params = params
        self.plots = plots
        self.fsync = fsync
        self.rec: RunDirWriter | None = None
        self.summary: dict[str, Any] | None = None
        self._client: py_trees.blackboard.Client | None = None
        self._backend: Any = None

    # -- RunObserver hook ----------------------------------------------------------------------------
    def start(self, mission: Any, backend: Any, tree: py_trees.trees.BehaviourTree) -> None:
        """Open the run directory (run.json, truth.npz, telemetry.csv, cloud_frames.f32)."""
        params = self.params or ReportParams(desired_standoff=desired_standoff(tree.root, mission.parameters))
        truth = world_truth(backend)
        self.rec = RunDirWriter(self.run_dir, truth=truth, params=params, info=self.info, fsync=self.fsync)
        client = py_trees.blackboard.Client(name="BlackboardRecorder")
        for key in READ_KEYS:
            remap = self.remappings.get(key.name)
            if remap is not None:
                client.register_key(key=key.name, access=Access.READ, remap_to=keys.absolute(remap))
            else:
                client.register_key(key=key.name, access=Access.READ)
        self._client = client
        self._backend = backend
        self._frame_seq = int(self._read(keys.FRAME_SEQ, 0) or 0)
        self._scene_seq = self._read(keys.SCENE_SEQ, None)
        self._loops_seen: set[tuple[int, int]] = set()
        self._view_poses = 0
        self._last_ref: Any = self._read(keys.REFERENCE, None)
        self._solves = len(backend.stats.nmpc_solve_times) if isinstance(backend, NmpcTelemetry) else 0
        self.events.start(self.run_dir, self.info, truth, params.desired_standoff, backend.time())

    def on_tick(self, tree: py_trees.trees.BehaviourTree, backend: Any) -> None:
        """One telemetry row for this control step; the new frame's cloud when one was gathered."""
        assert self.rec is not None, "start() was not called"
        state = backend.state()
        tip = tree.tip()
        behaviour = type(tip).__name__ if tip is not None else ""
        inspecting = behaviour == "Inspect"

        ref = self._read(keys.REFERENCE, None)
        new_view_pose = inspecting and ref is not None and ref is not self._last_ref
        if new_view_pose:
            self._view_poses += 1
        self._last_ref = ref
        if inspecting:
            level = int(self._read(keys.INSPECTION_LEVEL, 0) or 0)
            done = int(self._read(keys.STRUCTURES, 0) or 0)
            self._loops_seen.add((done, level))

        poi = self._read(keys.POI, None)
        dist_poi = None
        if poi is not None:
            dist_poi = float(np.linalg.norm(np.asarray(poi, dtype=float) - np.asarray(state.position)))
        scene = self._read(keys.SCENE, None)
        seq = self._read(keys.SCENE_SEQ, None)
        scored = scene is not None and seq is not None and seq != self._scene_seq
        self._scene_seq = seq

        nmpc = solve_ms = fails = None
        if isinstance(backend, NmpcTelemetry):
            times = backend.stats.nmpc_solve_times
            new = times[self._solves :]
            self._solves = len(times)
            fails = int(backend.stats.nmpc_failures)
            if new:  # no solve since the last row (on the ground): leave the columns empty
                nmpc = backend.last_nmpc
                solve_ms = 1000.0 * float(np.median(new))

        row = self.rec.step(
            backend.time(),
            state=state,
            reference=ref,
            dist_poi=dist_poi,
            similarity=float(scene.similarity) if scored else None,
            threshold=float(scene.threshold) if scene is not None else None,
            revisit=bool(scored and scene.revisit),
            behaviour=behaviour,
            loop=len(self._loops_seen),
            view_pose=self._view_poses,
            nmpc=nmpc,
            nmpc_solve_ms=solve_ms,
            nmpc_fail_count=fails,
            collision=self._collision(backend, state),
            fault=self._fault_marks(backend),
            safety=backend.take_marks() if isinstance(backend, SafetyMarks) else [],
            true_position=backend.true_state().position if isinstance(backend, TrueStateSource) else None,
        )
        self.events.tick(tree, backend, row, poi, new_view_pose)

        frame_seq = int(self._read(keys.FRAME_SEQ, 0) or 0)
        if frame_seq != self._frame_seq:
            self._frame_seq = frame_seq
            cloud = self._read(keys.CLOUD, None)
            if cloud is not None and len(cloud):
                self.rec.add_cloud(np.asarray(cloud, dtype=float))
            if cloud is not None and self.events.hub:
                raw, capture = self._read(keys.FRAME, None), self._read(keys.CAPTURE_POSE, None)
                self.events.frame(backend.time(), cloud, raw, capture)

    def on_message(self, text: str) -> None:
        """A line of what the runner did (a safety rule, the hold, the landing), as it happens."""
        self.events.message(text, "warning", "runner")

    def finish(
        self, outcome: str, interrupted: bool, messages: Sequence[str] = (), **info: Any
    ) -> dict[str, Any] | None:
        """Close the files and derive cloud.ply, the shape, plots and summary.json; returns the summary.
        ``messages`` (what the runner did: time limit, safety rule, landing) go to run.json."""
        if self._client is not None:
            self._client.unregister(clear=False)
            self._client = None
        if self.rec is None:
            return None
        if messages:
            info.setdefault("messages", list(messages))
        if isinstance(self._backend, FailureReport) and self._backend.failure:
            info.setdefault("failure", self._backend.failure)
        if isinstance(self._backend, SafetyMarks):  # what the seen-space map cost (docs/safety.md)
            info.setdefault("safety_map", self._backend.map_report())
        injector = getattr(self._backend, "fault_injector", None)
        if isinstance(injector, FaultInjector):  # the injected faults' log (flie_bt.faults.FaultEvent)
            info.setdefault("fault_events", [dataclasses.asdict(e) for e in injector.events])
        if self.events.hub.errors:
            info.setdefault("recording_errors", list(self.events.hub.errors))
        try:
            self.summary = self.rec.finish(outcome, plots=self.plots, interrupted=interrupted, **info)
        finally:  # the subscribers close their files whether or not the report could be derived
            self.events.end(outcome, self.run_dir, self.summary)
        return self.summary

    # -- helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _fault_marks(backend: Any) -> list[str]:
        """The ``fault`` column: what the backend's injector marks now (none without an injector)."""
        injector = getattr(backend, "fault_injector", None)
        return injector.marks(backend.time()) if isinstance(injector, FaultInjector) else []

    def _read(self, key: keys.Key, default: Any) -> Any:
        assert self._client is not None
        try:
            return self._client.get(key.name)
        except KeyError:
            return default

    @staticmethod
    def _collision(backend: Any, state: Any) -> bool:
        """In contact with a structure: the backend's failure reason says so; a backend that gives no
        reason (the scripted one) fails only on contact, so FAILED is the contact there."""
        if isinstance(backend, FailureReport):
            return "collision" in (backend.failure or "")
        return state.flight_state == FlightState.FAILED
