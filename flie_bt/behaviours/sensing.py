"""Data gathering: copy the backend's state onto the blackboard at the front of every tick.

``GatherPose`` runs every tick (cheap). ``GatherFrame`` captures only when a decision behaviour has set
``/flie/frame/request``: rendering a frame costs ~80 ms in simulation, and a map-free planner needs a
frame only at each reached view pose.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from flie_bt.backends.base import FlightState
from flie_bt.behaviours import common, keys
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import FilterParams, filter_frame


class GatherPose(FlieBehaviour):
    """Copy the vehicle state ξ onto the blackboard.

    Writes: ``/flie/pose`` (VehicleState); ``/flie/outcome`` when the vehicle has failed.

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
    )
    WRITES = (keys.POSE, keys.OUTCOME)

    def update(self) -> Status:
        """Read the backend's state and publish it."""
        assert self.backend is not None
        state = self.backend.state()
        self.write(keys.POSE, state)
        if state.flight_state == FlightState.FAILED and self.params.fail_on_vehicle_failure:
            self.write(keys.OUTCOME, "vehicle failed")
            self.feedback_message = "vehicle reports FAILED"
            return Status.FAILURE
        self.feedback_message = (
            f"p={common.fmt_xyz(state.position)} yaw={np.degrees(state.yaw):.0f}° {state.flight_state.value}"
        )
        return Status.SUCCESS


class GatherFrame(FlieBehaviour):
    """Capture and filter a frame when one was requested; publish P_c, the RGB image and the capture pose.

    Reads: ``/flie/frame/request``.
    Writes: ``/flie/frame/request`` (cleared on capture), ``/flie/frame/seq`` (+1 per capture),
    ``/flie/frame/stamp``, ``/flie/frame/raw``, ``/flie/frame/pose``, ``/flie/cloud`` (P_c, (M,3) world),
    ``/flie/rgb``.

    Status: SUCCESS every tick (also when nothing was requested, or the backend had no frame: the request
    then stays pending); FAILURE only if the backend or the filter raises.
    """

    PARAMETERS = (
        common.MIN_RANGE,
        Parameter("max_range", float, 1.5, "m", 0.0, 50.0, doc="Farthest depth kept (optical z)."),
        common.LATERAL_LIMIT,
        common.GROUND_MASK,
        common.VOXEL_SIZE,
        common.STRIDE,
        Parameter("always", bool, False, doc="Capture every tick, requested or not (costly in simulation)."),
    )
    WRITES = (
        keys.FRAME_REQUEST,
        keys.FRAME_SEQ,
        keys.FRAME_STAMP,
        keys.FRAME,
        keys.CAPTURE_POSE,
        keys.CLOUD,
        keys.RGB,
    )

    def setup(self, **kwargs: object) -> None:
        """Keep the backend and publish empty initial values, so readers never find a key missing."""
        super().setup(**kwargs)
        self.filter_params = FilterParams(
            min_range=self.params.min_range,
            max_range=self.params.max_range,
            lateral_limit=self.params.lateral_limit,
            ground_mask=self.params.ground_mask,
            voxel_size=self.params.voxel_size,
            stride=self.params.stride,
        )
        self.blackboard.set(keys.FRAME_REQUEST.name, False, overwrite=False)
        self.blackboard.set(keys.FRAME_SEQ.name, 0, overwrite=False)
        self.blackboard.set(keys.FRAME.name, None, overwrite=False)
        self.blackboard.set(keys.CLOUD.name, np.zeros((0, 3)), overwrite=False)
        self.blackboard.set(keys.RGB.name, None, overwrite=False)

    def update(self) -> Status:
        """Capture if requested."""
        assert self.backend is not None
        if not (self.params.always or self.read(keys.FRAME_REQUEST, False)):
            self.feedback_message = "idle (no frame requested)"
            return Status.SUCCESS
        frame = self.backend.frame()
        if frame is None:
            self.feedback_message = "no frame available yet; request pending"
            return Status.SUCCESS
        cloud = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.filter_params)
        seq = int(self.read(keys.FRAME_SEQ, 0)) + 1
        self.write(keys.FRAME, frame)
        self.write(keys.CLOUD, cloud)
        self.write(keys.RGB, frame.rgb)
        self.write(keys.CAPTURE_POSE, self.backend.state())
        self.write(keys.FRAME_STAMP, frame.stamp)
        self.write(keys.FRAME_SEQ, seq)
        self.write(keys.FRAME_REQUEST, False)
        self.feedback_message = f"frame {seq} at t={frame.stamp:.2f} s: {len(cloud)} points in P_c"
        return Status.SUCCESS
