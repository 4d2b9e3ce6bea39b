"""Data gathering: copy the backend's state onto the blackboard at the front of every tick.

``GatherPose`` runs every tick (cheap). ``GatherFrame`` captures only when a decision behaviour has set
``/flie/frame/request``: rendering a frame costs ~80 ms in simulation, and a map-free planner needs a
frame only at each reached view pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours import common, formatting
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import FilterParams, filter_frame
from flie_bt.perception.surfaces import VOXEL_SIZE, SurfaceLedger
from flie_bt.planning.trail import extend_trail
from flie_bt.platform import FlightState
from flie_bt.safety.rules import CameraStallRule, Facts, SafetyParams
from flie_bt.safety.stop import DOWN, HoldThenLand

_AIRBORNE = (FlightState.TAKING_OFF, FlightState.FLYING)


class GatherPose(FlieBehaviour):
    """Copy the vehicle state ξ onto the blackboard.

    Writes: ``/flie/pose`` (VehicleState); ``/flie/trail`` (the flown path: a point every
    ``trail_spacing`` metres while taking off or flying; routes back follow it); ``/flie/outcome`` when
    the vehicle has failed.

    Status: SUCCESS every tick; FAILURE when the backend reports FlightState.FAILED (crash, lost link)
    and ``fail_on_vehicle_failure`` is set, so the mission stops; FAILURE if the backend raises.
    """

    PARAMETERS = (
        Parameter(
            "fail_on_vehicle_failure",
            bool,
            True,
            doc="Return FAILURE when the vehicle reports FAILED (stops the tree).",
        ),
        Parameter(
            "trail_spacing",
            float,
            0.25,
            "m",
            0.0,
            100.0,
            doc="Record the flown path (/flie/trail) a point every this many metres; 0 = off.",
        ),
    )
    READS = (keys.TRAIL,)
    WRITES = (keys.POSE, keys.TRAIL, keys.OUTCOME)

    def update(self) -> Status:
        """Read the backend's state and publish it."""
        assert self.backend is not None
        state = self.backend.state()
        self.write(keys.POSE, state)
        if self.params.trail_spacing > 0 and state.flight_state in _AIRBORNE:
            trail = self.read(keys.TRAIL, None)
            trail = np.zeros((0, 3)) if trail is None else trail
            longer = extend_trail(trail, state.position, self.params.trail_spacing)
            if longer is not trail:
                self.write(keys.TRAIL, longer)
        if state.flight_state == FlightState.FAILED and self.params.fail_on_vehicle_failure:
            self.write(keys.OUTCOME, "vehicle failed")
            self.feedback_message = "vehicle reports FAILED"
            return Status.FAILURE
        self.feedback_message = f"{formatting.pose(state.position, state.yaw)} {state.flight_state.value}"
        return Status.SUCCESS


class GatherFrame(FlieBehaviour):
    """Capture and filter a frame when one was requested; publish the frame, P_c and the capture pose.

    Reads: ``/flie/frame/request``.
    Writes: ``/flie/frame/request`` (cleared on capture), ``/flie/frame/seq`` (+1 per capture),
    ``/flie/frame/stamp``, ``/flie/frame/raw`` (its RGB is read from there, by SceneRecog: a simulated
    frame renders it only then), ``/flie/frame/pose``, ``/flie/cloud`` (P_c, (M,3) world);
    ``/flie/surfaces`` (the surface ledger: each frame to ``seen_range``, and its P_c; LookBack reads
    it); ``/flie/outcome`` and ``/flie/reference`` when the camera has failed (below).

    Bad frames are never published (with ``reject_invalid``): a frame without a single valid depth pixel
    (all 0 or NaN: a dead or blinded sensor) or whose stamp is not newer than the previous frame's (a
    stalled camera hands out its last frame again) is dropped and the request stays pending, so the
    decision behaviours keep waiting where they are (their last reference holds the vehicle) and the next
    tick asks again. A frame only ever becomes a view pose once it is new and has depth.

    Camera failure: when a request has stayed pending for ``frame_timeout`` seconds (backend time)
    without a valid frame (the safety package's camera-stall rule), GatherFrame holds the current pose for
    the mission's ``safety.hold_time`` (handed to ``setup(safety=...)`` by the runner; the ``safety:``
    default without it), lands the vehicle (:class:`~flie_bt.safety.stop.HoldThenLand`) and writes the
    outcome ``camera failed: ...``; the decision subtree behind it is no longer ticked.

    Status: SUCCESS every tick (also when nothing was requested, or the frame was missing or rejected: the
    request then stays pending); RUNNING while holding and landing after a camera failure, then FAILURE
    once landed (the mission ends); FAILURE if the backend or the filter raises.
    """

    PARAMETERS = (
        common.MIN_RANGE,
        common.MAX_RANGE,
        common.LATERAL_LIMIT,
        common.GROUND_MASK,
        common.VOXEL_SIZE,
        common.STRIDE,
        Parameter("always", bool, False, doc="Capture every tick, requested or not (costly in simulation)."),
        Parameter(
            "seen_range",
            float,
            3.0,
            "m",
            0.0,
            50.0,
            doc="The surface ledger (/flie/surfaces) counts a surface seen out to this depth (0.1 m voxels, "
            "every 3rd pixel: ~0.6 ms a frame); 0 = no ledger. LookBack flies to what was seen but never "
            "in P_c.",
        ),
        Parameter(
            "reject_invalid",
            bool,
            True,
            doc="Drop frames without valid depth (all 0/NaN) or not newer than the last (a stalled camera).",
        ),
        Parameter(
            "frame_timeout",
            float,
            10.0,
            "s",
            0.0,
            3600.0,
            doc="Pending this long without a valid frame: hold, land, outcome 'camera failed'; 0: off.",
        ),
    )
    WRITES = (
        keys.FRAME_REQUEST,
        keys.FRAME_SEQ,
        keys.FRAME_STAMP,
        keys.FRAME,
        keys.CAPTURE_POSE,
        keys.CLOUD,
        keys.SURFACES,
        keys.OUTCOME,
        keys.REFERENCE,
    )

    def __init__(
        self, name: str | None = None, remappings: Mapping[str, str] | None = None, **parameters: Any
    ) -> None:
        super().__init__(name=name, remappings=remappings, **parameters)
        self._stop = HoldThenLand(SafetyParams().hold_time)  # the mission's, once setup has it
        self._stall = CameraStallRule(self.params.frame_timeout)
        self.filter_params = FilterParams(
            min_range=self.params.min_range,
            max_range=self.params.max_range,
            lateral_limit=self.params.lateral_limit,
            ground_mask=self.params.ground_mask,
            voxel_size=self.params.voxel_size,
            stride=self.params.stride,
        )
        self.seen_params = (
            FilterParams(
                min_range=self.params.min_range,
                max_range=self.params.seen_range,
                lateral_limit=self.params.seen_range,
                ground_mask=self.params.ground_mask,
                voxel_size=VOXEL_SIZE,
                stride=3,
            )
            if self.params.seen_range > self.params.min_range
            else None
        )
        self._last_stamp: float | None = None  # stamp of the last frame handed out (accepted or not)
        self._pending_since: float | None = None  # backend time the pending request started waiting
        self._failed: str | None = None  # set once the camera has failed: landing

    def setup(self, **kwargs: Any) -> None:
        """Keep the backend and the mission's hold time; publish empty initial values, so readers never
        find a key missing."""
        super().setup(**kwargs)
        safety = kwargs.get("safety")
        if isinstance(safety, SafetyParams):
            self._stop = HoldThenLand(safety.hold_time)
        self.blackboard.set(keys.FRAME_REQUEST.name, False, overwrite=False)
        self.blackboard.set(keys.FRAME_SEQ.name, 0, overwrite=False)
        self.blackboard.set(keys.FRAME.name, None, overwrite=False)
        self.blackboard.set(keys.CLOUD.name, np.zeros((0, 3)), overwrite=False)
        self.blackboard.set(keys.SURFACES.name, SurfaceLedger(), overwrite=False)

    def update(self) -> Status:
        """Capture if requested; drop bad frames; past ``frame_timeout`` without a good one, land."""
        assert self.backend is not None
        if self._failed is not None:
            return self._land()
        if not (self.params.always or self.read(keys.FRAME_REQUEST, False)):
            self._pending_since = None
            self.feedback_message = "idle (no frame requested)"
            return Status.SUCCESS
        now = self.backend.time()
        if self._pending_since is None:
            self._pending_since = now
        frame = self.backend.frame()
        problem = "no frame available" if frame is None else self._invalid(frame)
        if problem is not None:
            waited = now - self._pending_since
            if self._stall.check(Facts(now, camera_waiting_since=self._pending_since)) is not None:
                return self._camera_failed(f"no valid frame for {waited:.1f} s (last: {problem})")
            self.feedback_message = f"{problem}; request pending ({waited:.1f} s)"
            return Status.SUCCESS
        self._pending_since = None
        cloud = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.filter_params)
        ledger = self.read(keys.SURFACES, None) if self.seen_params is not None else None
        if ledger is not None:
            seen = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.seen_params)
            ledger.add_frame(np.asarray(frame.T_world_optical, dtype=float)[:3, 3], seen, cloud)
        seq = int(self.read(keys.FRAME_SEQ, 0)) + 1
        self.write(keys.FRAME, frame)
        self.write(keys.CLOUD, cloud)
        self.write(keys.CAPTURE_POSE, self.backend.state())
        self.write(keys.FRAME_STAMP, frame.stamp)
        self.write(keys.FRAME_SEQ, seq)
        self.write(keys.FRAME_REQUEST, False)
        self.feedback_message = f"frame {seq} at t={frame.stamp:.2f} s: {len(cloud)} points in P_c"
        return Status.SUCCESS

    def _invalid(self, frame: object) -> str | None:
        """Why ``frame`` must not be published (None: it is fine). Remembers its stamp."""
        stamp = float(getattr(frame, "stamp", math.nan))
        last, self._last_stamp = self._last_stamp, stamp
        if not self.params.reject_invalid:
            return None
        if last is not None and not stamp > last:
            return f"stale frame (stamp {stamp:.2f} s again: camera stalled)"
        depth = np.asarray(getattr(frame, "depth", None), dtype=float)
        if depth.size == 0 or not np.any(np.isfinite(depth) & (depth > 0.0)):
            kind = "NaN" if depth.size and np.all(np.isnan(depth)) else "empty"
            return f"invalid frame ({kind} depth)"
        return None

    def _camera_failed(self, why: str) -> Status:
        """Hold where the vehicle is, start landing, record the outcome."""
        assert self.backend is not None
        self._failed = f"camera failed: {why}"
        self.write(keys.OUTCOME, self._failed)
        state = self.backend.state()
        if state.flight_state not in DOWN and state.flight_state != FlightState.LANDING:
            hold = self._stop.start(state, self.backend.time())  # the landing follows after hold_time
            self.send(hold.position, hold.yaw)
        self.logger.warning(self._failed)
        return self._land()

    def _land(self) -> Status:
        """Hold until the landing is due, command it once, and wait until the vehicle is down."""
        assert self.backend is not None and self._failed is not None
        state = self.backend.state()
        if state.flight_state in DOWN:
            self.feedback_message = f"{self._failed}; landed"
            return Status.FAILURE
        if self._stop.land_due(self.backend.time()):
            self.backend.land()
            self._reference = None  # the landing is the command now: a stop must not hold (terminate)
        landing = self._stop.landing or self._stop.hold is None  # no hold: it was landing already
        self.feedback_message = f"{self._failed}; {'landing' if landing else 'holding, then landing'}"
        return Status.RUNNING
