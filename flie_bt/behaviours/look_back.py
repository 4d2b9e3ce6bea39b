"""LookBack: once a structure is finished, fly to what its inspection saw but never inspected.

The paper's loop is greedy: each view pose comes from the nearest point of the current frame. Round a
cluster it follows the outside and passes the mouth of a pocket between the members; the pocket's
faces are seen from there, beyond P_c's range, and never inspected (benchmark gen901: the inner faces
of a T's concave corner behind a low block). The surface ledger (``/flie/surfaces``, kept by
GatherFrame) knows what was seen and what was in P_c; the views come from
:func:`flie_bt.planning.look_back.look_back_views`, for what lies inside the base loop (the structure
the loop went round, not a neighbour it saw). The loop itself never reads the ledger: it stays
per-frame, as in the paper.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours import common, formatting
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import FilterParams
from flie_bt.planning.inspection import ViewPose, positions
from flie_bt.planning.levels import inside_loop
from flie_bt.planning.look_back import LookBackParams, look_back_views
from flie_bt.platform import ReferenceRefusedError


class LookBack(FlieBehaviour):
    """Fly views at the surfaces of the finished structure that were seen but never in P_c.

    Reads: ``/flie/pose``, ``/flie/surfaces``, ``/flie/inspection/poses`` (the base loop: what lies
    inside it is the structure), ``/flie/frame/seq``.
    Writes: ``/flie/reference``, ``/flie/frame/request`` (a frame at each view: its P_c joins the
    run's cloud, and the ledger).

    A view the safety layer refuses, or that it stops short of, or not reached within ``timeout``, is
    skipped. Status: SUCCESS once every view is flown or skipped (at once when nothing was missed);
    RUNNING while flying; FAILURE only on an error.
    """

    PARAMETERS = (
        common.D_SAFETY,
        common.HFOV,
        common.VFOV,
        common.MIN_RANGE,
        common.MAX_RANGE,
        common.LATERAL_LIMIT,
        common.MIN_ALTITUDE,
        Parameter(
            "clearance",
            float,
            0.8,
            "m",
            0.0,
            20.0,
            doc="A view pose keeps this far from every surface seen: in a pocket narrower than "
            "d_safety + clearance there is none, and the pocket is passed by, as the loop passes it.",
        ),
        Parameter(
            "min_voxels",
            int,
            8,
            "voxels",
            1,
            100000,
            doc="A view must take in at least this many missed 0.1 m voxels (0.08 m² of surface).",
        ),
        Parameter(
            "max_views", int, 12, "views", 0, 1000, doc="At most this many views per structure; 0 = off."
        ),
        Parameter(
            "min_frames",
            int,
            2,
            "frames",
            1,
            1000,
            doc="A surface counts as seen once this many frames saw it (a depth outlier rarely twice).",
        ),
        *common.MOTION,
    )
    READS = (keys.POSE, keys.SURFACES, keys.INSPECTION_POSES, keys.FRAME_SEQ)
    WRITES = (keys.REFERENCE, keys.FRAME_REQUEST)

    def initialise(self) -> None:
        """Plan the views and send the first."""
        p = self.params
        self.arrival = Arrival(p.position_tolerance, p.yaw_tolerance, p.settle_time)
        self.views = self._plan()
        self._index, self._flown, self._waiting_frame = -1, 0, False
        self._next()

    def _plan(self) -> list[ViewPose]:
        """The views at what the ledger saw inside the base loop and never had in P_c."""
        p = self.params
        ledger = self.read(keys.SURFACES, None)
        loop = positions(self.read(keys.INSPECTION_POSES, []) or [])
        if ledger is None or p.max_views == 0 or len(loop) < 3:
            return []
        missed, facing = ledger.uninspected(p.min_frames)
        ours = inside_loop(missed, loop)
        params = LookBackParams(
            d_safety=p.d_safety,
            clearance=p.clearance,
            min_altitude=p.min_altitude,
            crop=FilterParams(min_range=p.min_range, max_range=p.max_range, lateral_limit=p.lateral_limit),
            hfov_deg=p.hfov_deg,
            vfov_deg=p.vfov_deg,
            min_voxels=p.min_voxels,
            max_views=p.max_views,
        )
        here = np.asarray(self.pose().position, dtype=float)
        views = look_back_views(missed[ours], facing[ours], ledger.seen(), here, params)
        if views:
            self.logger.info(
                f"{int(ours.sum())} voxels seen and never inspected: {len(views)} view(s) at "
                + ", ".join(formatting.pose(v.position, v.yaw) for v in views)
            )
        return views

    def _next(self) -> None:
        """Send the next view the safety layer accepts."""
        assert self.backend is not None
        self._waiting_frame = False
        self.arrival.reset()
        while self._index + 1 < len(self.views):
            self._index += 1
            view = self.views[self._index]
            try:
                self.send(view.position, view.yaw)
            except ReferenceRefusedError as refusal:
                self.logger.info(f"look-back view {self._index + 1} refused: {refusal}")
                continue
            self._start = self.backend.time()
            return
        self._index = len(self.views)

    def update(self) -> Status:
        """Fly to each view, take a frame there, go on."""
        assert self.backend is not None
        total = len(self.views)
        if self._index >= total:
            self.feedback_message = f"looked back: {self._flown} of {total} view(s) flown"
            return Status.SUCCESS
        view = self.views[self._index]
        blocked = self._safety_block()
        if blocked is not None:
            self.logger.info(f"look-back view {self._index + 1} skipped: {blocked}")
            self._next()
            return self.update()
        if self._waiting_frame:
            if self.frame_arrived():
                self._flown += 1
                self._next()
                return self.update()
        elif self.arrival.update(self.pose(), view.position, view.yaw):
            self.request_frame()
            self._waiting_frame = True
        elif self.params.timeout and self.backend.time() - self._start > self.params.timeout:
            self.logger.info(f"look-back view {self._index + 1} not reached in {self.params.timeout:.0f} s")
            self._next()
            return self.update()
        self.feedback_message = (
            f"look-back view {self._index + 1}/{total} at {formatting.pose(view.position, view.yaw)}"
            + (": waiting for a frame" if self._waiting_frame else "")
        )
        return Status.RUNNING
