"""Conditions the FLIE tree branches on: is a structure in view, is an inspection engaged."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours import common
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.planning.exclusion import exclude_near


class StructureInView(FlieBehaviour):
    """Is there a structure (not one already inspected) in the filtered cloud P_c?

    With ``fresh`` it first requests a frame and waits for it (RUNNING), so the answer is about the
    current pose, not a frame taken elsewhere (e.g. before an approach).

    Reads: ``/flie/cloud``, ``/flie/frame/seq``, ``/flie/inspected/pois``. Writes: ``/flie/frame/request``.

    Status: RUNNING while waiting for the fresh frame; SUCCESS when P_c, less the points near finished
    structures, has at least ``min_points`` points; FAILURE otherwise.
    """

    PARAMETERS = (
        Parameter("fresh", bool, True, doc="Request a new frame before deciding."),
        Parameter("min_points", int, 1, "points", 1, 10**7, doc="Points needed to count as a structure."),
        common.EXCLUDE_RADIUS,
    )
    READS = (keys.CLOUD, keys.FRAME_SEQ, keys.INSPECTED_POIS)
    WRITES = (keys.FRAME_REQUEST,)

    def initialise(self) -> None:
        """Request a frame if ``fresh``."""
        if self.params.fresh:
            self.request_frame()

    def update(self) -> Status:
        """Count the points."""
        if self.params.fresh and not self.frame_arrived():
            self.feedback_message = "waiting for a fresh frame"
            return Status.RUNNING
        raw = self.read(keys.CLOUD, None)
        cloud = exclude_near(
            np.zeros((0, 3)) if raw is None else raw,
            self.read(keys.INSPECTED_POIS, None),
            self.params.exclude_radius,
        )
        if len(cloud) >= self.params.min_points:
            self.feedback_message = f"structure in view: {len(cloud)} points"
            return Status.SUCCESS
        self.feedback_message = f"no structure in view ({len(cloud)} points < {self.params.min_points})"
        return Status.FAILURE


class InspectionEngaged(FlieBehaviour):
    """Was an inspection in progress when the structure was lost (Algorithm 2's ``engaged``)?

    Reads: ``/flie/engaged``. Status: SUCCESS if True, FAILURE if False or never set.
    """

    READS = (keys.ENGAGED,)
    NEEDS_BACKEND = False

    def update(self) -> Status:
        """Check the flag."""
        if self.read(keys.ENGAGED, False):
            self.feedback_message = "inspection engaged"
            return Status.SUCCESS
        self.feedback_message = "no inspection engaged"
        return Status.FAILURE
