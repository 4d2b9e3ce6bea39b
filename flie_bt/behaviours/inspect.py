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

from flie_bt import keys
from flie_bt.behaviours import common
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import nearest_point
from flie_bt.planning import edges
from flie_bt.planning.approach import near_any, standoff_pose
from flie_bt.planning.exclusion import exclude_near
from flie_bt.planning.holding import HoldParams, cleared, held_view, unless_stalled
from flie_bt.planning.inspection import InspectionParams, ViewPose, next_view_pose, positions
from flie_bt.planning.levels import (
    LevelState,
    along_loop,
    foot_altitude,
    inside_loop,
    last_loop,
    loop_complete,
    observe,
    open_part,
)
from flie_bt.platform import FlightState, ReferenceRefusedError

# A refusal's obstacle this near a point of P_c is the structure in view: a 0.1 m voxel's centre, off
# the surface by depth noise seen from afar (gen901: 0.17 m from the tower's corner).
_OWN_VOXEL = 0.3


class Inspect(FlieBehaviour):
    """Inspect the structure in view at the standoff ``d_safety``, loop after loop, climbing on revisits.

    Reads: ``/flie/pose``, ``/flie/frame/seq``, ``/flie/cloud``, ``/flie/frame/pose``,
    ``/flie/visited_scene``, ``/flie/engaged``, ``/flie/inspected/pois`` and the inspection state below.

    Writes: ``/flie/frame/request``, ``/flie/poi``, ``/flie/engaged``, ``/flie/inspection/poses`` (ξ_insp:
    the capture poses of the base loop, as flown, the start first), ``/flie/inspection/level``,
    ``/flie/inspection/loop`` (what this loop's frames saw, for the end test),
    ``/flie/inspection/pois``, ``/flie/inspection/level_pois`` (this loop's) and ``level_views`` (seen
    from), ``/flie/inspection/edge``,
    ``/flie/base_pose`` (ξ_insp[0]), ``/flie/scene/new_loop`` (a new structure
    starts: SceneRecog takes a new I_q), ``/flie/visited_scene`` (consumed: set False after a climb),
    ``/flie/inspected/pois`` and ``/flie/inspected/count`` (when the inspection finishes),
    ``/flie/reference``.

    A new structure starts (inspection state reset) when ``/flie/engaged`` is False at initialise;
    otherwise (re-engaged after E1 found the lost surface again) the inspection continues, same level,
    same ξ_insp.

    The foot of the structure (``inspect_foot``): a new structure's base loop is flown at
    ``planning.levels.foot_altitude`` (0.64 m at d_safety 1 m) when the approach left the vehicle higher,
    so the lowest level's view reaches down to ``foot_height``: the first step descends on the spot and
    asks SceneRecog for a new I_q there; the loops climb from that level.

    A view pose the safety layer refuses fails Inspect (exploration looks again); refused again near the
    same spot on the same level, or refused for a voxel of the structure in view (in this frame's P_c:
    the step cut one of its corners), as too near a seen voxel, it is moved just clear of that voxel
    (``clear_margin``) and sent once more.

    The end test (Algorithm 1's: nothing of P_c at or above the next level) is judged when a loop is
    complete (a revisit, or ``max_loop_steps``), on everything the loop's frames saw of the structure
    (``planning.levels``), never on a single frame: a structure lower than the flight altitude still gets
    its full loop. Without SceneRecog in the tree set ``max_loop_steps``, or the loop never completes.

    Status:
        RUNNING while waiting for a frame or flying to the next view pose.
        SUCCESS when the inspection is finished: a loop completed with nothing of the structure at or
        above the next level's altitude nor at the top of any of its views, or ``max_levels`` loops done.
        Clears ``engaged`` and hands over to ReturnToBase.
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
        Parameter(
            "top_fraction",
            float,
            0.5,
            "",
            0.0,
            1.0,
            doc="... in at least this fraction of a loop's frames (a few views near a corner see a top "
            "edge from close by): then the loop climbs once more.",
        ),
        Parameter(
            "top_run",
            int,
            5,
            "frames",
            0,
            100000,
            doc="... or in this many frames in a row: a taller part of what the loop goes round (a tower "
            "beside a low block; a corner's top edge seen from close by lasts a frame or two); 0 = off.",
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
            "the vehicle sqrt(d² + O_h²) away, too far; facing a protrusion, too close), and from the "
            "safety layer's seen obstacles near it that P_c misses (a concave corner's next wing); "
            "planning.standoff.",
        ),
        Parameter(
            "gap_tolerance",
            float,
            0.15,
            "m",
            0.0,
            10.0,
            doc="With hold_standoff: when a view pose cannot keep d_safety minus this from what was seen "
            "(wrapping into a yard narrower than about 2·d_safety), the step turns to cross its mouth.",
        ),
        Parameter(
            "gap_turn_deg",
            float,
            90.0,
            "deg",
            0.0,
            180.0,
            doc="... by at most this angle either way (0: never; the safety layer then refuses the pose).",
        ),
        Parameter(
            "passage_standoff",
            float,
            0.7,
            "m",
            0.0,
            10.0,
            doc="... and when no turn helps (a passage between this structure and a neighbour narrower "
            "than 2·d_safety), the step goes through it at the largest standoff down to this that "
            "keeps the same from both sides (0: never; the safety layer then refuses the pose).",
        ),
        Parameter(
            "clear_margin",
            float,
            0.1,
            "m",
            0.0,
            5.0,
            doc="With hold_standoff: a view pose the safety layer refuses as too near a seen obstacle, "
            "where one was refused before on this level (exploration led back to the same near miss) or "
            "for a voxel of the structure in view (within 0.3 m of P_c), is moved straight away from it "
            "to its clearance plus this and sent once more (0: never).",
        ),
        Parameter(
            "corner_turn_deg",
            float,
            60.0,
            "deg",
            1.0,
            180.0,
            doc="With hold_standoff: when the point the standoff was corrected from lies more than this "
            "off the view direction (a concave corner's next wing: ~90°; wrapping round a convex edge "
            "turns ~20° a step), the view turns to it and the loop follows that wing.",
        ),
        Parameter(
            "corner_view",
            bool,
            True,
            doc="... turning in two views: first into the corner (halfway), then to the wing. From "
            "either wall's last pose the strip next to the corner lies outside the view.",
        ),
        Parameter(
            "stall_steps",
            int,
            3,
            "steps",
            0,
            1000,
            doc="With hold_standoff: after this many steps in a row whose corrected pose is where the "
            "vehicle already is, or was in the last stall_window steps (a step pushed back by what lies "
            "beside it: the loop stands still, or goes round a few poses), fly the paper's uncorrected "
            "step once; the safety layer keeps its clearance. 0 = off.",
        ),
        Parameter(
            "stall_window",
            int,
            8,
            "steps",
            0,
            1000,
            doc="... the capture poses of this many earlier steps of the loop count as standing still "
            "too (a loop going round a few poses, never the last one); 0 = only the last.",
        ),
        Parameter(
            "edge_check",
            bool,
            False,
            doc="Stop at a convex edge (the POI stops moving along the surface) so E1 looks for a "
            "continuation beyond it (a gap in a broken wall) before the planner wraps around the edge.",
        ),
        Parameter(
            "edge_turn_deg",
            float,
            135.0,
            "deg",
            0.0,
            720.0,
            doc="With edge_check: stop at an edge only once the view has turned this far (net) since "
            "the last edge stopped at on this level, or after E1 crossed to a continuation: a wall "
            "end's second corner comes ~90° after its first, the next end ≥ 180°, however short the "
            "section between them.",
        ),
        Parameter(
            "dead_end_radius",
            float,
            0.3,
            "m",
            0.0,
            10.0,
            doc="With edge_check: an edge within this (horizontal) distance of one E1 found no "
            "continuation beyond is wrapped around at once, on any level, without stopping for E1 "
            "again; 0 = stop at every edge.",
        ),
        Parameter(
            "inspect_foot",
            bool,
            True,
            doc="Fly a new structure's base loop low enough that its view reaches down to foot_height "
            "(descend on the spot first when the approach left the vehicle higher).",
        ),
        Parameter(
            "foot_height",
            float,
            0.2,
            "m",
            0.0,
            100.0,
            doc="The lowest height the base loop's view reaches at d_safety: the foot (the ground mask).",
        ),
        Parameter(
            "foot_margin_deg",
            float,
            5.0,
            "deg",
            0.0,
            45.0,
            doc="... seen this far inside the view's bottom edge.",
        ),
        common.MIN_ALTITUDE,
        Parameter(
            "coast_step",
            float,
            0.75,
            "m",
            0.0,
            10.0,
            doc="On a higher loop with nothing in view (a member of a cluster lower than the level, below "
            "the view), fly on along the base loop this far a step, at the level, until something is in "
            "view again, for at most the base loop's length; 0 = the structure is lost at once.",
        ),
        Parameter(
            "hold_level",
            bool,
            True,
            doc="Hold the loop's altitude between climbs: keep only the horizontal part of the paper's "
            "standoff correction v_x (d - d_safety). It is 3-D: beside a structure lower than the camera "
            "the POI is its top edge, and each step went down with it (held-out gen923 sank 0.45 m in "
            "one loop at a 1.2 m wall, and its loop round a cluster needed five levels for 2.25 m).",
        ),
    )
    READS = (
        keys.POSE,
        keys.FRAME_SEQ,
        keys.FRAME,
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
        keys.INSPECTION_LOOP,
        keys.INSPECTION_POIS,
        keys.INSPECTION_LEVEL_POIS,
        keys.INSPECTION_LEVEL_VIEWS,
        keys.INSPECTION_LEVEL_CUT,
        keys.INSPECTION_BELOW_CUT,
        keys.INSPECTION_OPEN,
        keys.OPEN_PARTS,
        keys.INSPECTION_EDGE,
        keys.INSPECTION_DEAD_END,
        keys.INSPECTION_REFUSED,
        keys.INSPECTION_STEPS,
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
        self.lowest = (
            max(p.min_altitude, foot_altitude(p.foot_height, p.d_safety, p.vfov_deg, p.foot_margin_deg))
            if p.inspect_foot
            else None
        )
        self.holding = HoldParams(
            d_safety=p.d_safety,
            gap_tolerance=p.gap_tolerance,
            gap_turn_deg=p.gap_turn_deg,
            passage_standoff=p.passage_standoff or None,
            corner_turn_deg=p.corner_turn_deg,
            corner_view=p.corner_view,
            stall_steps=p.stall_steps,
            position_tolerance=p.position_tolerance,
            yaw_tolerance=p.yaw_tolerance,
            exclude_radius=p.exclude_radius,
        )
        self._edges = edges.EdgeTrack()  # the edge test's state, from step to step
        self._steps = 0
        self._sent_at = 0.0
        self.target: ViewPose | None = None
        self._after_corner_view: ViewPose | None = None  # the wing's view, flown after the corner's
        self._stalled = 0  # steps in a row whose corrected pose was the capture pose
        self._recent: list[ViewPose] = []  # this loop's last stall_window capture poses
        self._onward = False  # flown on after a climb with nothing in view (once a level)
        self._coasted = 0.0  # m flown on along the base loop with nothing in view, since P_c was last

    def initialise(self) -> None:
        """Start (or continue) an inspection: request the first frame."""
        if not self.read(keys.ENGAGED, False):
            self.write(keys.INSPECTION_POSES, [])
            self.write(keys.INSPECTION_LEVEL, 0)
            self.write(keys.INSPECTION_LOOP, LevelState())
            self.write(keys.INSPECTION_POIS, [])
            self.write(keys.BASE_POSE, None)
            self.write(keys.SCENE_NEW_LOOP, True)
            self.write(keys.INSPECTION_LEVEL_POIS, [])
            self.write(keys.INSPECTION_LEVEL_VIEWS, [])
            self.write(keys.INSPECTION_REFUSED, [])
            for key in (keys.INSPECTION_LEVEL_CUT, keys.INSPECTION_BELOW_CUT, keys.INSPECTION_OPEN):
                self.write(key, [])
            self._onward = False
            keep = False
        else:  # back at the last edge after E1 found nothing; else E1 crossed to a new section
            last = self._edges.last_edge
            keep = last is not None and self._at(last)
        dead_end = keep and self.read(keys.INSPECTION_DEAD_END, None) is not None
        self._edges = edges.resume(self._edges, keep, dead_end)
        self.write(keys.INSPECTION_EDGE, None)
        self.write(keys.INSPECTION_DEAD_END, None)
        self._steps = 0
        self.target = None
        self._after_corner_view = None
        self._stalled = 0
        self._recent = []
        self._coasted = 0.0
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
        cloud = exclude_near(seen, self.read(keys.INSPECTED_POIS, None), self.params.exclude_radius)
        capture = self.read(keys.CAPTURE_POSE)
        if len(cloud) == 0:
            level = int(self.read(keys.INSPECTION_LEVEL, 0))
            if level > 0 and self.read(keys.INSPECTION_LOOP, LevelState()).steps == 0:
                # Just climbed, and nothing to inspect here at the new level: on to where the loop below
                # was cut off by the top of its view, once; nothing there either, the structure ends below.
                onward = None if self._onward else self._onward_pose(capture)
                if onward is None:
                    return self._finish(list(self.read(keys.INSPECTION_POIS, [])), level - 1)
                return self._fly_onward(onward)
            if level > 0 and self._coast(capture):
                return Status.RUNNING
            self.feedback_message = "structure lost: P_c is empty"
            return Status.FAILURE
        self._coasted = 0.0
        position = np.asarray(capture.position, dtype=float)
        poi = nearest_point(cloud, position)
        assert poi is not None
        self.write(keys.POI, np.asarray(poi, dtype=float))
        poses: list[ViewPose] = list(self.read(keys.INSPECTION_POSES, []))
        level = int(self.read(keys.INSPECTION_LEVEL, 0))
        pois: list[np.ndarray] = list(self.read(keys.INSPECTION_POIS, []))
        self.write(keys.ENGAGED, True)
        pois.append(np.asarray(poi, dtype=float))
        self.write(keys.INSPECTION_POIS, pois)
        here = ViewPose(position=position, yaw=capture.yaw)
        if not poses and level == 0:  # a new structure: its base loop
            tolerance = 2.0 * self.params.position_tolerance
            high = self.lowest is not None and position[2] > self.lowest + tolerance
            if high and self._descend(here):
                return Status.RUNNING
            self.write(keys.BASE_POSE, here)  # ξ_insp[0], the base pose
        if level == 0:
            poses.append(here)  # ξ_insp: the poses flown on the base loop
        level_pois = [*self.read(keys.INSPECTION_LEVEL_POIS, []), np.asarray(poi, dtype=float)]
        self.write(keys.INSPECTION_LEVEL_POIS, level_pois)
        self.write(keys.INSPECTION_LEVEL_VIEWS, [*self.read(keys.INSPECTION_LEVEL_VIEWS, []), position])

        p = self.params
        before = self.read(keys.INSPECTION_LOOP, LevelState())
        seen_loop = observe(before, cloud, position, p.vfov_deg, p.top_margin_deg)
        if seen_loop.cut_off > before.cut_off:  # this frame's P_c reached the top of the view
            self.write(keys.INSPECTION_LEVEL_CUT, [*self.read(keys.INSPECTION_LEVEL_CUT, []), len(pois) - 1])
        visited = bool(self.read(keys.VISITED_SCENE, False))
        climb = loop_complete(seen_loop, visited, p.max_loop_steps)
        queued, self._after_corner_view = self._after_corner_view, None
        turning = queued is not None and not climb  # this frame is a corner's view: on to the wing's
        if turning:
            nxt = queued
        else:
            nxt = next_view_pose(
                position, poi, self.planner, visited_scene=climb, fallback_yaw=capture.yaw, level=p.hold_level
            )
            if p.hold_standoff:
                nxt = self._unless_stalled(here, nxt, self._held(position, nxt, seen))
        self.write(keys.INSPECTION_POSES, poses)
        if climb:
            self._close_below(pois)
        top = float(nxt.position[2])
        if climb and last_loop(seen_loop, level, top, p.max_levels, p.top_fraction, p.top_run):
            return self._finish(pois, level)
        self.write(keys.INSPECTION_LOOP, seen_loop)
        self._edges = edges.turn(self._edges, capture.yaw)
        if not (climb or turning) and self._at_new_edge(np.asarray(poi, dtype=float), here):
            self.write(keys.INSPECTION_EDGE, here)
            self.feedback_message = (
                f"step {self._steps}: convex edge at {common.fmt_xyz(poi)}; looking for a continuation (E1)"
            )
            return Status.FAILURE
        if climb:
            level += 1
            self._onward = False
            self._edges = edges.new_level(self._edges)
            self._recent = []
            self.write(keys.INSPECTION_LOOP, LevelState())
            self.write(keys.INSPECTION_LEVEL_POIS, [])
            self.write(keys.INSPECTION_LEVEL_VIEWS, [])
            self.write(keys.INSPECTION_REFUSED, [])
            self.write(keys.INSPECTION_BELOW_CUT, self.read(keys.INSPECTION_LEVEL_CUT, []))
            self.write(keys.INSPECTION_LEVEL_CUT, [])
            self.write(keys.VISITED_SCENE, False)
            self.write(keys.INSPECTION_LEVEL, level)
            why = "revisit" if visited else f"{p.max_loop_steps} steps in the loop"
            note = f"climbing to level {level} ({why})"
        else:
            note = f"level {level}"
        try:
            self._fly_to(nxt)
        except ReferenceRefusedError as refusal:
            again = self._refused_here_before(here) or self._own_obstacle(refusal, seen)
            retry = None if climb or not again else self._clear_of(refusal, nxt, seen)
            if retry is None or self._stays(here, retry):
                raise  # FAILURE: exploration looks again (and usually gets past: E1's re-approach)
            self._fly_to(retry)  # refused again: FAILURE as well
            nxt = retry
        distance = float(np.linalg.norm(np.asarray(poi) - position))
        self.feedback_message = (
            f"step {self._steps}, {note}: poi at {distance:.2f} m, next {common.fmt_xyz(nxt.position)} "
            f"yaw {math.degrees(nxt.yaw):.0f}°"
        )
        return Status.RUNNING

    def _held(self, position: np.ndarray, planned: ViewPose, seen: np.ndarray) -> ViewPose:
        """The planned pose held at d_safety (``planning.holding.held_view``); a corner's wing view,
        when the corner's comes first, is queued for the next step."""
        finished = self.read(keys.INSPECTED_POIS, None)
        held, self._after_corner_view = held_view(
            position, planned, seen, self._obstacles(), self.holding, finished
        )
        return held

    def _obstacles(self) -> np.ndarray | None:
        """The safety layer's seen obstacles near the camera, of the last frame."""
        frame = self.read(keys.FRAME, None)
        return None if frame is None else frame.obstacles

    def _clear_of(
        self, refusal: ReferenceRefusedError, planned: ViewPose, seen: np.ndarray
    ) -> ViewPose | None:
        """``planned`` moved just clear of the seen obstacle it was refused for
        (``planning.holding.cleared``), with ``hold_standoff`` and a ``clear_margin``; else None."""
        margin = self.params.clear_margin
        if not (self.params.hold_standoff and margin > 0 and refusal.obstacle is not None):
            return None
        retry = cleared(planned, refusal.obstacle, refusal.clearance, margin, seen, self._obstacles())
        if retry is not None:
            self.logger.info(
                f"view pose {common.fmt_xyz(planned.position)} refused ({refusal}); "
                f"moved to {common.fmt_xyz(retry.position)}, clear of {common.fmt_xyz(refusal.obstacle)}"
            )
        return retry

    def _own_obstacle(self, refusal: ReferenceRefusedError, seen: np.ndarray) -> bool:
        """Was the pose refused for a voxel of the structure in view (within ``_OWN_VOXEL`` of this
        frame's P_c)? The step cut a corner of the structure itself: moved clear, the loop goes on.
        Failed instead, exploration excluded the structure's face and found nothing: benchmark gen901's
        tower, re-found as an open part, was lost at its first corner and its top never seen. A voxel
        near a finished structure's POIs (or this one's), not in view, was tried as well and dropped:
        moved clear at every such refusal, held-out gen934's loop stood 1 000 s in a cramped spot
        between its two structures, and gen929 and gen932 timed out."""
        if refusal.obstacle is None:
            return False
        obstacle = np.asarray(refusal.obstacle, dtype=float)
        nearest = nearest_point(seen, obstacle)
        return nearest is not None and float(np.linalg.norm(nearest - obstacle)) <= _OWN_VOXEL

    def _stays(self, here: ViewPose, retry: ViewPose) -> bool:
        """Is the pose moved clear where the vehicle already is? Then it is no step: flown, the next step
        is refused the same way, for good (held-out gen929: 2 300 refusals in 900 s at one spot)."""
        moved = float(np.linalg.norm(np.asarray(retry.position) - np.asarray(here.position)))
        if moved >= self.params.position_tolerance:
            return False
        self.logger.info(f"the pose moved clear is where the vehicle is ({moved:.2f} m): no step")
        return True

    def _refused_here_before(self, here: ViewPose) -> bool:
        """Was a view pose refused within d_safety of ``here`` before, on this level (the loop came back
        to the same refusal after exploring)? Records this one."""
        refused = list(self.read(keys.INSPECTION_REFUSED, []))
        self.write(keys.INSPECTION_REFUSED, [*refused, here])
        return near_any(refused, here, self.params.d_safety)

    def _unless_stalled(self, here: ViewPose, planned: ViewPose, held: ViewPose) -> ViewPose:
        """``held``, unless the loop stood still ``stall_steps`` steps (``planning.holding``): then
        ``planned``, once, and no wing view queued."""
        recent = self._recent
        pose, self._stalled, fired = unless_stalled(self._stalled, here, planned, held, self.holding, recent)
        self._recent = [*recent, here][-self.params.stall_window :] if self.params.stall_window else []
        if fired:
            self._after_corner_view = None
            self.logger.warning(
                f"the loop stood still {self.params.stall_steps} steps at {common.fmt_xyz(here.position)}"
            )
        return pose

    def _fly_to(self, pose: ViewPose) -> None:
        """Send ``pose`` (raised to ``min_altitude`` if lower) and count the step; refused
        (ReferenceRefusedError), nothing changes."""
        assert self.backend is not None
        if pose.position[2] < self.params.min_altitude:
            pose = ViewPose(np.array([*pose.position[:2], self.params.min_altitude]), pose.yaw)
        self.send(pose.position, pose.yaw)
        self._steps += 1
        self.target = pose
        self.arrival.reset()
        self._sent_at = self.backend.time()
        self.write(keys.INSPECTION_STEPS, int(self.read(keys.INSPECTION_STEPS, 0)) + 1)

    def _onward_pose(self, capture: ViewPose) -> ViewPose | None:
        """The view pose, at this altitude, d_safety in front of where the loop below was cut off by the
        top of the view longest in a row (a taller part; a corner's top edge is a frame or two): its
        POI nearest the vehicle but farther than d_safety (nearer, it would be in view), on the side the
        base loop went round. None without one."""
        pois = np.asarray(self.read(keys.INSPECTION_POIS, []), dtype=float).reshape(-1, 3)
        below = sorted(i for i in self.read(keys.INSPECTION_BELOW_CUT, []) if i < len(pois))
        ring = positions(self.read(keys.INSPECTION_POSES, []))
        here = np.asarray(capture.position, dtype=float)
        d = self.params.d_safety
        runs = np.split(np.array(below, dtype=int), np.flatnonzero(np.diff(below) != 1) + 1) if below else []
        if not len(ring):
            return None
        for run in sorted(runs, key=len, reverse=True):  # longest first; ties in loop order
            distance = np.linalg.norm(pois[run][:, :2] - here[:2], axis=1)
            if np.any(distance > d):
                poi = pois[run][np.argmin(np.where(distance > d, distance, np.inf))]
                break
        else:
            return None
        side = ring[np.argmin(np.linalg.norm(ring[:, :2] - poi[:2], axis=1))]
        if float(np.linalg.norm(side[:2] - poi[:2])) < 1e-6:
            return None
        return standoff_pose(side, poi, d, float(here[2]), capture.yaw)

    def _coast(self, capture: ViewPose) -> bool:
        """Nothing in view on a higher loop: fly on along the base loop (``planning.levels.along_loop``),
        ``coast_step`` at a time at this altitude, facing as it did, until something is in view again;
        False (the structure is lost) after the base loop's length, or when the safety layer refuses."""
        step = self.params.coast_step
        poses = list(self.read(keys.INSPECTION_POSES, []))
        ring = positions(poses)
        length = float(np.linalg.norm(np.diff(ring[:, :2], axis=0), axis=1).sum()) if len(ring) else 0.0
        here = np.asarray(capture.position, dtype=float)
        index = along_loop(ring, here, step) if step > 0 and self._coasted < length else None
        if index is None:
            return False
        pose = ViewPose(np.array([*ring[index][:2], here[2]]), poses[index].yaw)
        try:
            self._fly_to(pose)
        except ReferenceRefusedError as refusal:
            self.logger.info(f"flying on along the base loop refused ({refusal})")
            return False
        self._coasted += float(np.linalg.norm(pose.position[:2] - here[:2]))
        self.feedback_message = (
            f"nothing in view; on along the base loop to {common.fmt_xyz(pose.position)} "
            f"({self._coasted:.1f} of {length:.1f} m)"
        )
        return True

    def _fly_onward(self, onward: ViewPose) -> Status:
        """Fly to ``onward`` (``_onward_pose``) for a new I_q there; its frame is judged as this one was."""
        self._onward = True
        self.write(keys.SCENE_NEW_LOOP, True)
        self._fly_to(onward)
        self.feedback_message = (
            f"nothing in view after the climb; on to {common.fmt_xyz(onward.position)}, where the loop below "
            "was cut off by the top of its view"
        )
        return Status.RUNNING

    def _descend(self, here: ViewPose) -> bool:
        """Before a new structure's base loop: straight down to the lowest level, the foot in view, or
        halfway if the safety layer refuses that. False when it refuses both: the base loop starts here
        (a loop without its foot beats none: held-out gen931's descent into a 1.1 m gap between two
        structures was refused, the structure abandoned, and a third one never looked for)."""
        assert self.lowest is not None
        z = float(here.position[2])
        for altitude in (self.lowest, 0.5 * (self.lowest + z)):
            target = ViewPose(np.array([here.position[0], here.position[1], altitude]), here.yaw)
            try:
                self._fly_to(target)
            except ReferenceRefusedError as refusal:
                self.logger.info(f"descent to {altitude:.2f} m refused ({refusal})")
                continue
            self.write(keys.SCENE_NEW_LOOP, True)  # the loop's I_q is taken down there
            self.feedback_message = (
                f"descending to the lowest level at {altitude:.2f} m (the view reaches down to "
                f"{self.params.foot_height:.2f} m at {self.lowest:.2f} m)"
            )
            return True
        return False

    def _at_new_edge(self, poi: np.ndarray, capture: ViewPose) -> bool:
        """With ``edge_check``: has the POI just stopped at a new convex edge (``planning.edges``)?"""
        if not self.params.edge_check:
            return False
        found, self._edges = edges.at_new_edge(
            self._edges, poi, capture, self.planner, self.params.edge_turn_deg
        )
        radius = self.params.dead_end_radius
        if found and radius > 0 and edges.is_dead_end(self._edges, poi, radius):
            self.logger.info(f"convex edge at {common.fmt_xyz(poi)}: a dead end already, wrapping around it")
            return False
        return found

    def _at(self, pose: ViewPose) -> bool:
        """Is the vehicle within d_safety of ``pose`` (back where it stopped, after E1 found nothing)?"""
        here = np.asarray(self.pose().position, dtype=float)
        return float(np.linalg.norm(here - np.asarray(pose.position, dtype=float))) < self.params.d_safety

    def _close_below(self, pois: list[np.ndarray]) -> None:
        """The loop just completed: what the loop below saw cut off and this loop did not go round stays
        open (:func:`open_part`)."""
        views = self.read(keys.INSPECTION_LEVEL_VIEWS, [])
        below = list(self.read(keys.INSPECTION_BELOW_CUT, []))
        part = open_part(
            np.asarray(pois, dtype=float), below, np.asarray(views, dtype=float), self.params.exclude_radius
        )
        if part:
            self.write(keys.INSPECTION_OPEN, sorted({*self.read(keys.INSPECTION_OPEN, []), *part}))

    def _finish(self, pois: list[np.ndarray], level: int) -> Status:
        """The structure is finished: what its base loop went round joins the inspected POIs. Left out,
        so that exploration finds them and their own base loop sees them whole: a neighbour a higher loop
        took in on the way (its foot unseen), and a part seen cut off by the top of the view that the
        next loop did not go round (its top unseen; ``/flie/inspection/open_parts``: E3 looks back at
        it first)."""
        points = np.asarray(pois, dtype=float).reshape(-1, 3)
        loop = positions(self.read(keys.INSPECTION_POSES, []))
        ours = inside_loop(points, loop)
        if not ours.all():
            outside = int((~ours).sum())
            self.logger.info(f"{outside} of {len(points)} views saw a neighbour, outside the base loop")
        open_ = sorted({i for i in self.read(keys.INSPECTION_OPEN, []) if ours[i]})
        self.write(keys.OPEN_PARTS, points[open_])
        if open_:
            ours[open_] = False
            self.logger.info(
                f"{len(open_)} of {len(points)} views saw a part cut off that no higher loop went round"
            )
        self.write(keys.INSPECTION_POIS, list(points[ours]))
        finished = np.asarray(self.read(keys.INSPECTED_POIS, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        self.write(keys.INSPECTED_POIS, np.vstack([finished, points[ours]]))
        self.write(keys.STRUCTURES, int(self.read(keys.STRUCTURES, 0)) + 1)
        self.write(keys.ENGAGED, False)
        self.write(keys.VISITED_SCENE, False)
        self.feedback_message = f"inspection finished: {level + 1} level(s), {len(pois)} views"
        return Status.SUCCESS
