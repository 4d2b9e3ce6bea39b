"""Inspect: the paper's recursive view planner (Algorithm 1), one step per reached view pose.

A step is: take a fresh frame at the reached pose, find p_poi (the point of P_c nearest the MAV), plan
the next view pose ξ+ (horizontal overlap step along v_y, standoff correction along v_x, plus a vertical
step when scene recognition reported a revisit), check the end of inspection, and fly to ξ+. The step
is taken from the *capture* pose, so the planner stays map-free: every decision uses the current frame.
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from flie_bt.backends.base import FlightState
from flie_bt.behaviours import common, keys
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import nearest_point
from flie_bt.planning.inspection import (
    InspectionParams,
    ViewPose,
    inspection_finished,
    next_view_pose,
    overlaps,
)


class Inspect(FlieBehaviour):
    """Inspect the structure in view at the standoff ``d_safety``, loop after loop, climbing on revisits.

    Reads: ``/flie/pose``, ``/flie/frame/seq``, ``/flie/cloud``, ``/flie/frame/pose``,
    ``/flie/visited_scene``, ``/flie/engaged``, ``/flie/inspected/pois`` and the inspection state below.

    Writes: ``/flie/frame/request``, ``/flie/poi``, ``/flie/engaged``, ``/flie/inspection/poses`` (ξ_insp:
    the start pose and every view pose planned on the base loop), ``/flie/inspection/level``,
    ``/flie/inspection/pois``, ``/flie/inspection/level_pois`` (this loop's), ``/flie/inspection/edge``,
    ``/flie/base_pose`` (ξ_insp[0]), ``/flie/scene/new_loop`` (a new structure
    starts: SceneRecog takes a new I_q), ``/flie/visited_scene`` (consumed: set False after a climb),
    ``/flie/inspected/pois`` and ``/flie/inspected/count`` (when the inspection finishes),
    ``/flie/reference``.

    A new structure starts (inspection state reset) when ``/flie/engaged`` is False at initialise;
    otherwise (re-engaged after E1 found the lost surface again) the inspection continues, same level,
    same ξ_insp.

    Status:
        RUNNING while waiting for a frame or flying to the next view pose.
        SUCCESS when the inspection is finished: no point of P_c at or above the next view pose's
        altitude (Algorithm 1's end test), or ``max_levels`` loops done. Clears ``engaged`` and hands over
        to ReturnToBase.
        FAILURE when P_c is empty (structure lost: explore; ``engaged`` stays set on a re-engaged
        structure, so E1 runs), when a view pose is not reached within ``timeout``, or on an error.
        With ``edge_check``, also FAILURE at a convex edge (``/flie/inspection/edge`` set to the
        capture pose, ``engaged`` kept): E1 looks beyond it for a continuation (a broken wall's next
        section) and, finding none, sends the vehicle back to that pose to wrap around the edge.
    """

    PARAMETERS = (
        common.D_SAFETY,
        common.HFOV,
        common.VFOV,
        common.GAMMA_H,
        common.GAMMA_V,
        common.CLIMB,
        *common.MOTION,
        common.EXCLUDE_RADIUS,
        Parameter(
            "top_margin_deg",
            float,
            3.0,
            "deg",
            0.0,
            45.0,
            doc="Keep inspecting while P_c reaches within this angle of the view's top edge; 0 = off.",
        ),
        Parameter("max_levels", int, 0, "loops", 0, 1000, doc="Stop after this many loops; 0 = no limit."),
        Parameter(
            "max_loop_steps",
            int,
            0,
            "steps",
            0,
            100000,
            doc="Climb anyway after this many steps in one loop (if scene recognition never fires); 0 = off.",
        ),
        Parameter(
            "hold_standoff",
            bool,
            False,
            doc="Correct the next view pose to d_safety from the nearest point of P_c to *it* (the "
            "paper's step holds d_safety only to the current POI: wrapping around an edge it leaves "
            "the vehicle sqrt(d² + O_h²) away, too far; facing a protrusion, too close).",
        ),
        Parameter(
            "edge_check",
            bool,
            False,
            doc="Stop at a convex edge (the POI stops moving along the surface) so E1 looks for a "
            "continuation beyond it (a gap in a broken wall) before the planner wraps around the edge.",
        ),
        Parameter(
            "edge_spacing",
            float,
            1.2,
            "m",
            0.0,
            100.0,
            doc="With edge_check: an edge within this horizontal distance of the last one checked on "
            "the same level is wrapped without stopping (the second corner of a wall's end).",
        ),
    )
    READS = (
        keys.POSE,
        keys.FRAME_SEQ,
        keys.CLOUD,
        keys.CAPTURE_POSE,
        keys.VISITED_SCENE,
    )
    WRITES = (
        keys.FRAME_REQUEST,
        keys.POI,
        keys.ENGAGED,
        keys.INSPECTION_POSES,
        keys.INSPECTION_LEVEL,
        keys.INSPECTION_POIS,
        keys.INSPECTION_LEVEL_POIS,
        keys.INSPECTION_EDGE,
        keys.INSPECTED_POIS,
        keys.STRUCTURES,
        keys.BASE_POSE,
        keys.SCENE_NEW_LOOP,
        keys.VISITED_SCENE,
        keys.REFERENCE,
    )

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(name=name, remappings=remappings, **parameters)
        p = self.params
        self.planner = InspectionParams(
            hfov_deg=p.hfov_deg,
            vfov_deg=p.vfov_deg,
            gamma_h=p.gamma_h,
            gamma_v=p.gamma_v,
            d_safety=p.d_safety,
            climb=p.climb,
        )
        self.arrival = Arrival(p.position_tolerance, p.yaw_tolerance, p.settle_time)

    def initialise(self) -> None:
        """Start (or continue) an inspection: request the first frame."""
        if not self.read(keys.ENGAGED, False):
            self.write(keys.INSPECTION_POSES, [])
            self.write(keys.INSPECTION_LEVEL, 0)
            self.write(keys.INSPECTION_POIS, [])
            self.write(keys.BASE_POSE, None)
            self.write(keys.SCENE_NEW_LOOP, True)
            self.write(keys.INSPECTION_LEVEL_POIS, [])
            self._loop_steps = 0
            self._last_edge: np.ndarray | None = None
        self.write(keys.INSPECTION_EDGE, None)
        self._prev_poi: np.ndarray | None = None  # horizontal POI of the previous step (edge check)
        self._moving = False  # the POI moved along the surface at the previous step
        self._steps = 0
        self.target: ViewPose | None = None
        self.request_frame()

    def update(self) -> Status:
        """Wait for the frame, plan a step, or fly."""
        assert self.backend is not None
        if self.target is not None:
            return self._fly()
        if not self.frame_arrived():
            self.feedback_message = "waiting for a frame"
            return Status.RUNNING
        return self._step()

    def _fly(self) -> Status:
        assert self.backend is not None and self.target is not None
        state = self.pose()
        if state.flight_state == FlightState.FAILED:
            self.feedback_message = "vehicle failed"
            return Status.FAILURE
        if self.arrival.update(state, self.target.position, self.target.yaw):
            self.target = None
            self.request_frame()
            self.feedback_message = f"step {self._steps}: view pose reached; capturing"
            return Status.RUNNING
        elapsed = self.backend.time() - self._sent_at
        if self.params.timeout and elapsed > self.params.timeout:
            self.feedback_message = (
                f"view pose {common.fmt_xyz(self.target.position)} not reached in {elapsed:.1f} s"
            )
            return Status.FAILURE
        dp, dy = self.arrival.errors(state, self.target.position, self.target.yaw)
        self.feedback_message = f"step {self._steps}: flying, {dp:.2f} m and {math.degrees(dy):.0f}° to go"
        return Status.RUNNING

    def _step(self) -> Status:
        assert self.backend is not None
        seen = np.asarray(self.read(keys.CLOUD), dtype=float).reshape(-1, 3)
        # What to inspect: P_c less the finished structures. What to keep clear of: all of P_c.
        cloud = common.exclude_near(seen, self.read(keys.INSPECTED_POIS, None), self.params.exclude_radius)
        if len(cloud) == 0:
            self.feedback_message = "structure lost: P_c is empty"
            return Status.FAILURE
        capture = self.read(keys.CAPTURE_POSE)
        position = np.asarray(capture.position, dtype=float)
        poi = nearest_point(cloud, position)
        assert poi is not None
        self.write(keys.POI, np.asarray(poi, dtype=float))
        poses: list[ViewPose] = list(self.read(keys.INSPECTION_POSES, []))
        level = int(self.read(keys.INSPECTION_LEVEL, 0))
        pois: list[np.ndarray] = list(self.read(keys.INSPECTION_POIS, []))
        if not poses and level == 0:  # the start view: ξ_insp[0], the base pose
            start = ViewPose(position=position, yaw=capture.yaw)
            poses.append(start)
            self.write(keys.BASE_POSE, start)
            self._loop_steps = 0
        self.write(keys.ENGAGED, True)
        pois.append(np.asarray(poi, dtype=float))
        self.write(keys.INSPECTION_POIS, pois)
        level_pois = [*self.read(keys.INSPECTION_LEVEL_POIS, []), np.asarray(poi, dtype=float)]
        self.write(keys.INSPECTION_LEVEL_POIS, level_pois)

        self._loop_steps = getattr(self, "_loop_steps", 0) + 1
        visited = bool(self.read(keys.VISITED_SCENE, False))
        forced = bool(self.params.max_loop_steps) and self._loop_steps >= self.params.max_loop_steps
        climb = visited or forced
        nxt = next_view_pose(position, poi, self.planner, visited_scene=climb, fallback_yaw=capture.yaw)
        if self.params.hold_standoff:
            nxt = self._hold_standoff(nxt, seen)  # finished structures included: they are obstacles
        last_level = bool(self.params.max_levels) and climb and level + 1 >= self.params.max_levels
        top = self._reaches_top(cloud, position)
        if (inspection_finished(cloud, float(nxt.position[2])) and not top) or last_level:
            return self._finish(pois, level)
        if not climb and self._at_new_edge(np.asarray(poi, dtype=float), position):
            self.write(keys.INSPECTION_EDGE, ViewPose(position=position.copy(), yaw=float(capture.yaw)))
            self.feedback_message = (
                f"step {self._steps}: convex edge at {common.fmt_xyz(poi)}; looking for a continuation (E1)"
            )
            return Status.FAILURE
        if climb:
            level += 1
            self._loop_steps = 0
            self._last_edge = None
            self.write(keys.INSPECTION_LEVEL_POIS, [])
            self.write(keys.VISITED_SCENE, False)
            self.write(keys.INSPECTION_LEVEL, level)
            why = "revisit" if visited else f"{self.params.max_loop_steps} steps in the loop"
            note = f"climbing to level {level} ({why})"
        else:
            note = f"level {level}"
            if level == 0:
                poses.append(nxt)
        self.write(keys.INSPECTION_POSES, poses)
        self._steps += 1
        self.target = nxt
        self.arrival.reset()
        self._sent_at = self.backend.time()
        self.send(nxt.position, nxt.yaw)
        distance = float(np.linalg.norm(np.asarray(poi) - position))
        self.feedback_message = (
            f"step {self._steps}, {note}: poi at {distance:.2f} m, next {common.fmt_xyz(nxt.position)} "
            f"yaw {math.degrees(nxt.yaw):.0f}°"
        )
        return Status.RUNNING

    def _hold_standoff(self, pose: ViewPose, cloud: np.ndarray) -> ViewPose:
        """``pose`` moved horizontally so that the point of ``cloud`` nearest to it is d_safety away.

        On a flat face the planned pose already is (nothing changes); around an edge it is pulled in
        onto the d_safety circle about the edge; near a protrusion it is pushed out. The vertical
        offset to that point is kept (the 3-D standoff is what is held), the yaw is the planner's.
        ``cloud`` is the whole P_c, points near finished structures included: they no longer count as
        something to inspect, but they are still there to fly into.
        """
        target = np.asarray(pose.position, dtype=float)
        q = nearest_point(cloud, target)
        if q is None:
            return pose
        offset = target - np.asarray(q, dtype=float)
        horizontal = float(np.hypot(offset[0], offset[1]))
        d = self.params.d_safety
        if horizontal < 1e-6 or abs(offset[2]) >= d:
            return pose
        wanted = math.sqrt(d * d - offset[2] * offset[2])
        moved = target.copy()
        moved[:2] = np.asarray(q, dtype=float)[:2] + offset[:2] * (wanted / horizontal)
        return ViewPose(position=moved, yaw=pose.yaw)

    def _at_new_edge(self, poi: np.ndarray, position: np.ndarray) -> bool:
        """Has the POI just stopped moving along the surface (a convex edge) away from the last edge?

        On a face the nearest point advances about O_h a step; around a convex edge (a wall's end, the
        side of a gap) it stays on the edge while the planner wraps around it. Only the step where it
        *stops* counts, and not within ``edge_spacing`` of the last edge stopped at on this level.
        """
        if not self.params.edge_check:
            return False
        here = poi[:2].copy()
        prev, self._prev_poi = self._prev_poi, here
        if prev is None:
            return False
        o_h, _ = overlaps(float(np.linalg.norm(poi - position)), self.planner)
        stuck = float(np.linalg.norm(here - prev)) < 0.5 * o_h
        was_moving, self._moving = self._moving, not stuck
        last = getattr(self, "_last_edge", None)
        if not (stuck and was_moving):
            return False
        if last is not None and float(np.linalg.norm(here - last)) <= self.params.edge_spacing:
            return False
        self._last_edge = here
        return True

    def _reaches_top(self, cloud: np.ndarray, position: np.ndarray) -> bool:
        """Does the structure reach the top edge of the view (so it continues above what is seen)?

        Elevation of each point above the (level) camera against β/2: the paper's end test alone
        ends the inspection on the first climb when a face is seen square-on, because with γ_v = 0.5
        the next level, O_v = d·tan(β/2) higher, is exactly the top of the view.
        """
        if self.params.top_margin_deg <= 0:
            return False
        offset = np.asarray(cloud, dtype=float) - position
        elevation = np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1]))
        limit = math.radians(self.params.vfov_deg / 2.0 - self.params.top_margin_deg)
        return bool(np.any(elevation >= limit))

    def _finish(self, pois: list[np.ndarray], level: int) -> Status:
        finished = np.asarray(self.read(keys.INSPECTED_POIS, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        self.write(keys.INSPECTED_POIS, np.vstack([finished, np.asarray(pois).reshape(-1, 3)]))
        self.write(keys.STRUCTURES, int(self.read(keys.STRUCTURES, 0)) + 1)
        self.write(keys.ENGAGED, False)
        self.write(keys.VISITED_SCENE, False)
        self.feedback_message = f"inspection finished: {level + 1} level(s), {len(pois)} views"
        return Status.SUCCESS
