"""Exploration (Algorithm 2): E1, E2 and E3 look for a structure to inspect next.

Each policy flies through its views (E1/E2: headings turned on the spot; E3: the base loop's poses in
reverse, looking away from the structure), requests a frame at each, filters it with its own, longer
detection range, removes points near already-inspected structures, keeps the points in clusters of at
least ``min_cluster`` points (isolated depth-noise outliers are not a structure), and records the gain
G = |P_c|.
E1 and E2 pick the heading of largest G after the whole sweep; E3 stops at the first view with G > 0.

On success the policy writes ``/flie/explore/target``: the pose d_safety (horizontally) short of the
point nearest the MAV in that view's cloud, facing it. Flying there is left to
``GoTo(key="/flie/explore/target")``, so every policy ends the same way and the approach can be
decorated (timeout, retry) in the tree.

One behaviour does all three: each variant's constructor gives it its parts (:class:`Policy`: the
views, what else the score leaves out, what to do with the outcome), pure functions of ``planning``
(``sweeps``, ``exclusion``, ``approach``) wrapped in blackboard reads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours import common
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import FilterParams, cluster_points, filter_frame, nearest_point
from flie_bt.planning.approach import (
    approach_blocked,
    approach_pose,
    back_off,
    below_view,
    near_any,
    part_top,
    standoff_pose,
)
from flie_bt.planning.exclusion import continuation, exclude_near
from flie_bt.planning.exploration import best_index, e1_edge_headings, e1_headings, e2_headings, gain
from flie_bt.planning.inspection import ViewPose, positions
from flie_bt.planning.levels import inside_loop
from flie_bt.planning.sweeps import (
    Sweep,
    anchor_correction,
    backtrack_route,
    backtrack_sweep,
    backtrack_views,
    joined,
    open_part_views,
    spaced,
    turn_on_spot,
)
from flie_bt.platform import FlightState, ReferenceRefusedError, VehicleState


def _unchanged(cloud: np.ndarray, position: np.ndarray) -> np.ndarray:
    return cloud


def _nothing(found: bool) -> None:
    return None


def _none() -> str | None:
    return None


def _turning(
    headings: Callable[[float, float], np.ndarray], hfov_deg: float
) -> Callable[[VehicleState], Sweep]:
    """E1's or E2's sweep: ``headings`` (of the yaw and the FOV) turned through on the spot."""
    return lambda state: turn_on_spot(state.position, headings(state.yaw, math.radians(hfov_deg)))


@dataclass(frozen=True)
class Policy:
    """The parts of an exploration policy.

    ``sweep``: the views, from the vehicle state at initialise. ``excluded``: POIs whose surroundings
    do not count for G. ``narrow``: the scored cloud (seen from a position) less what else does not
    count. ``finished``: called once with the outcome. ``started``: called at the end of initialise,
    the first view under way; a reason returned fails the policy at once (E1's re-engagement limit).
    ``resumed``: asked when the policy fails; a note returned makes it succeed instead, with the
    target ``finished`` set (E1's return to an edge). ``first_hit``: stop at the first view with
    G > 0 (E3) instead of sweeping all (E1, E2).
    """

    name: str
    sweep: Callable[[VehicleState], Sweep]
    excluded: Callable[[], np.ndarray | None]
    narrow: Callable[[np.ndarray, np.ndarray], np.ndarray] = _unchanged
    finished: Callable[[bool], None] = _nothing
    started: Callable[[], str | None] = _none
    resumed: Callable[[], str | None] = _none
    first_hit: bool = False


class _Explore(FlieBehaviour):
    """Fly through the policy's views, capture, score, choose, publish the target."""

    PARAMETERS = (
        common.HFOV,
        common.VFOV,
        common.D_SAFETY,
        Parameter(
            "detection_range",
            float,
            3.0,
            "m",
            0.1,
            50.0,
            doc="Farthest depth counted for G (the paper's 1.5 m was forced by a small room).",
        ),
        common.MIN_RANGE,
        Parameter(
            "lateral_limit",
            float,
            3.0,
            "m",
            0.01,
            50.0,
            doc="Largest absolute optical x (lateral offset) counted for G.",
        ),
        common.GROUND_MASK,
        common.VOXEL_SIZE,
        common.STRIDE,
        Parameter(
            "min_gain", int, 1, "points", 1, 10**7, doc="A view counts as G > 0 from this many points."
        ),
        Parameter(
            "min_cluster",
            int,
            10,
            "points",
            1,
            10**7,
            doc="Count for G only points in clusters (linked closer than cluster_radius) of at least this "
            "many points: isolated depth-noise outliers are not a structure; 1 = every point counts.",
        ),
        Parameter(
            "cluster_radius",
            float,
            0.1,
            "m",
            0.001,
            10.0,
            doc="With min_cluster: two points closer than this belong to the same cluster (2 voxels).",
        ),
        Parameter(
            "skip_blocked",
            bool,
            True,
            doc="A view whose approach is blocked (backed off to within position_tolerance of the vehicle "
            "while its point is farther than d_safety) does not count: the next best view is taken.",
        ),
        Parameter(
            "fruitless_steps",
            int,
            0,
            "view poses",
            -1,
            1000,
            doc="The target approached last led nowhere when the inspection after it flew at most this "
            "many view poses before exploration ran again: it joins the rejected targets, as does the "
            "target chosen last when it comes up again more than max_repeats times; -1 = neither.",
        ),
        Parameter(
            "max_repeats",
            int,
            1,
            "",
            0,
            1000,
            doc="A target may come up again (within 2 position_tolerance, facing within half the view) "
            "this many times among the last repeat_window choices: on its second visit Inspect moves a "
            "step refused there before clear of the obstacle. One more, and the inspection is lost at "
            "the same place each time: rejected.",
        ),
        Parameter(
            "repeat_window",
            int,
            8,
            "choices",
            1,
            1000,
            doc="... counted over this many of the last choices of any policy, so that a cycle through a "
            "few spots (E3's leftover, E1 at an edge, E2 beside it) is caught as well as one spot again "
            "and again.",
        ),
        Parameter(
            "descend_to_part",
            bool,
            True,
            doc="A target whose part (what the view saw within d_safety of its point) would be below the "
            "view once approached is approached at the part's top, d_safety from its point, when no "
            "structure is engaged (an engaged structure's loop goes on at its level).",
        ),
        Parameter(
            "view_margin_deg",
            float,
            5.0,
            "deg",
            0.0,
            45.0,
            doc="... below the view: lower than this inside its bottom edge, at d_safety.",
        ),
        common.MIN_ALTITUDE,
        common.EXCLUDE_RADIUS,
        *common.MOTION,
    )
    READS = (
        keys.POSE,
        keys.FRAME_SEQ,
        keys.FRAME,
        keys.CAPTURE_POSE,
        keys.INSPECTED_POIS,
        keys.REJECTED,
        keys.INSPECTION_STEPS,
        keys.ENGAGED,
    )
    WRITES = (
        keys.FRAME_REQUEST,
        keys.GAINS,
        keys.TARGET,
        keys.LAST_CHOICE,
        keys.RECENT_CHOICES,
        keys.REJECTED,
        keys.PHASE,
        keys.REFERENCE,
    )

    def __init__(
        self,
        policy: Callable[[], Policy],
        name: str | None = None,
        remappings: dict[str, str] | None = None,
        **parameters: object,
    ):
        super().__init__(name=name, remappings=remappings, **parameters)
        p = self.params
        self.filter_params = FilterParams(
            min_range=p.min_range,
            max_range=p.detection_range,
            lateral_limit=p.lateral_limit,
            ground_mask=p.ground_mask,
            voxel_size=p.voxel_size,
            stride=p.stride,
        )
        self.arrival = Arrival(p.position_tolerance, p.yaw_tolerance, p.settle_time)
        self.anchor_params = FilterParams(
            min_range=p.min_range,
            max_range=p.detection_range,
            lateral_limit=1.0,
            ground_mask=p.ground_mask,
            voxel_size=p.voxel_size,
            stride=p.stride,
        )
        self.policy = policy()  # built by the variant, from self.params
        self.plan: list[ViewPose] = []
        self.transits: frozenset[int] = frozenset()  # indices of views only flown through on the way (E3)
        self.anchors: frozenset[int] = frozenset()  # indices of views that re-anchor instead of scoring (E3)
        self.fallbacks: dict[int, ViewPose] = {}  # view to try instead of a refused one, by index (E3)
        self.gains: list[tuple[float, int]] = []
        self.clouds: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # scored, position, whole view
        self.index = 0
        self.refused = 0
        self.blocked: set[int] = set()
        self.capturing = False
        self.offset = np.zeros(3)
        self._refusal: str | None = None  # why the policy fails at once (Policy.started)

    def initialise(self) -> None:
        """Plan the views and fly to the first."""
        state = self.pose()
        sweep = self.policy.sweep(state)
        self.plan, self.transits, self.anchors = list(sweep.views), sweep.transits, sweep.anchors
        self.fallbacks = dict(sweep.fallbacks)
        self.gains = []
        self.clouds = []
        self.index = 0
        self.refused = 0  # views skipped: the safety layer refused them
        self.blocked = set()  # views whose approach is blocked (skip_blocked)
        self.capturing = False
        self.offset = np.zeros(3)  # drift correction learnt by re-anchoring (E3), added to later views
        self.write(keys.PHASE, self.policy.name)
        self.write(keys.GAINS, [])
        self._reject_if_fruitless()
        self.write(keys.TARGET, None)
        if self.plan:
            self._fly_view()
        self._refusal = self.policy.started()
        if self._refusal is not None:
            self.plan = []  # update() fails at once

    def _reject_if_fruitless(self) -> None:
        """The target approached last led nowhere if the inspection flew ``fruitless_steps`` view poses
        at most since it was chosen (nothing to inspect there, or the first step refused): it joins
        ``/flie/explore/rejected``, so that no policy chooses it again. Chosen again from the same spot
        it would loop explore, approach, explore until the time limit. (E1's return to an edge is not
        a choice: it is not judged.)"""
        target = self.read(keys.TARGET, None)
        last = self.read(keys.LAST_CHOICE, None)
        if target is None or last is None or last[0] is not target or self.params.fruitless_steps < 0:
            return
        flown = int(self.read(keys.INSPECTION_STEPS, 0)) - last[1]
        if flown <= self.params.fruitless_steps:
            self._reject(target, f"led nowhere ({flown} view poses inspected after it)")

    def _reject(self, target: ViewPose, why: str) -> None:
        self.write(keys.REJECTED, [*(self.read(keys.REJECTED, None) or []), target])
        self.logger.info(f"the target {common.fmt_xyz(target.position)} {why}: rejected")

    def _view(self, index: int) -> ViewPose:
        view = self.plan[index]
        return ViewPose(view.position + self.offset, view.yaw)

    def _fly_view(self) -> None:
        """Head for the current view; one the safety layer refuses (no safe route to it: E3's
        backtracking past a structure seen since) is skipped, and the next is tried. So is one whose
        way the safety layer blocks later, on the way (``update``): the sweep goes on rather than fail."""
        assert self.backend is not None
        self.arrival.reset()
        self.capturing = False
        self._sent_at = self.backend.time()
        while self.index < len(self.plan):
            view = self._view(self.index)
            try:
                self.send(view.position, view.yaw)
                return
            except ReferenceRefusedError as refusal:
                fallback = self.fallbacks.pop(self.index, None)
                if fallback is not None:  # E3: the stored pose itself, without the outward margin
                    name = f"{self.policy.name} view {self.index + 1}"
                    self.logger.info(f"{name} refused ({refusal}); the stored pose instead")
                    self.plan[self.index] = fallback
                    continue
                self.refused += 1
                self.logger.warning(f"{self.policy.name} view {self.index + 1} skipped: {refusal}")
                self.index += 1

    def _anchor(self) -> str:
        """Face-the-structure view: correct the standoff to d_safety and keep the correction."""
        frame = self.read(keys.FRAME)
        capture = self.read(keys.CAPTURE_POSE)
        position = np.asarray(capture.position, dtype=float)
        if frame is None:
            return "no frame to re-anchor on"
        cloud = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.anchor_params)
        poi = nearest_point(cloud, position)
        anchor = None if poi is None else anchor_correction(position, poi, self.params.d_safety)
        if anchor is None:
            return "nothing to re-anchor on"
        distance, correction = anchor
        self.offset[:2] += correction
        return f"re-anchored: standoff {distance:.2f} m, correction {float(np.linalg.norm(correction)):.2f} m"

    def update(self) -> Status:
        """Turn/fly, capture, score; choose when done."""
        assert self.backend is not None
        if not self.plan:
            return self._give_up(self._refusal or f"{self.policy.name}: no views to explore")
        if self.index >= len(self.plan):  # the views left were refused
            return self._conclude()
        view = self._view(self.index)
        label = (
            f"{self.policy.name} view {self.index + 1}/{len(self.plan)} (yaw {math.degrees(view.yaw):.0f}°)"
        )
        if not self.capturing:
            state = self.pose()
            if state.flight_state == FlightState.FAILED:
                self.feedback_message = "vehicle failed"
                return Status.FAILURE
            blocked = self._safety_block()
            if blocked is not None:  # stopped on the way (a re-route blocked, a reactive stop): skip it
                self.refused += 1
                self.logger.warning(f"{label} skipped: {blocked}")
                self.index += 1
                self._fly_view()
                self.feedback_message = f"{label}: skipped ({blocked})"
                return Status.RUNNING
            if self.arrival.update(state, view.position, view.yaw):
                if self.index in self.transits:
                    self.index += 1
                    self._fly_view()
                    self.feedback_message = f"{label}: on the way along the flown path"
                    return Status.RUNNING
                self.request_frame()
                self.capturing = True
                self.feedback_message = f"{label}: capturing"
                return Status.RUNNING
            elapsed = self.backend.time() - self._sent_at
            if self.params.timeout and elapsed > self.params.timeout:
                return self._give_up(f"{label}: not reached in {elapsed:.1f} s")
            self.feedback_message = f"{label}: turning/flying"
            return Status.RUNNING
        if not self.frame_arrived():
            self.feedback_message = f"{label}: waiting for a frame"
            return Status.RUNNING
        if self.index in self.anchors:
            note = self._anchor()
            self.index += 1
            self._fly_view()
            self.feedback_message = f"{label}: {note}"
            return Status.RUNNING
        cloud, position, whole = self._score()
        cloud = cluster_points(cloud, self.params.cluster_radius, self.params.min_cluster)
        g = gain(cloud)
        g = g if g >= self.params.min_gain else 0
        self.gains.append((float(view.yaw), g))
        self.clouds.append((cloud, position, whole))
        self.write(keys.GAINS, list(self.gains))
        if self.policy.first_hit and g > 0:
            chosen = self._choose(len(self.gains) - 1)
            if chosen is not None:
                return chosen
            g = 0  # blocked: on to the next view
        self.index += 1
        if self.index < len(self.plan):
            self._fly_view()
            self.feedback_message = f"{label}: G = {g}; next view"
            return Status.RUNNING
        return self._conclude()

    def _conclude(self) -> Status:
        """After the last view: SUCCESS towards the best one that is not blocked, else FAILURE."""
        remaining = [0 if i in self.blocked else gv for i, (_, gv) in enumerate(self.gains)]
        while (best := best_index(remaining)) is not None:
            chosen = self._choose(best)
            if chosen is not None:
                return chosen
            remaining[best] = 0
        blocked = f" ({len(self.blocked)} blocked)" if self.blocked else ""
        refused = f" ({self.refused} refused by the safety layer)" if self.refused else ""
        return self._give_up(f"{self.policy.name}: G = 0 in all {len(self.gains)} views{blocked}{refused}")

    def _give_up(self, message: str) -> Status:
        """FAILURE with ``message``, the policy told; SUCCESS instead if it resumes (E1's edge)."""
        self.policy.finished(False)
        note = self.policy.resumed()
        self.feedback_message = message if note is None else message + note
        return Status.FAILURE if note is None else Status.SUCCESS

    def _finished_structures(self) -> np.ndarray | None:
        """POIs of the finished structures: their surroundings do not count for G."""
        return self.read(keys.INSPECTED_POIS, None)

    def _score(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The captured view's cloud that counts for G, where it was seen from, and everything seen
        (excluded or not, and what the safety layer saw near: the approach clears it all)."""
        frame = self.read(keys.FRAME)
        capture = self.read(keys.CAPTURE_POSE)
        position = np.asarray(capture.position, dtype=float)
        if frame is None:
            return np.zeros((0, 3)), position, np.zeros((0, 3))
        cloud = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.filter_params)
        obstacles = frame.obstacles if frame.obstacles is not None else np.zeros((0, 3))
        whole = np.vstack([cloud, np.asarray(obstacles, dtype=float).reshape(-1, 3)])
        cloud = exclude_near(cloud, self.policy.excluded(), self.params.exclude_radius)
        return self.policy.narrow(cloud, position), position, whole

    def _choose(self, index: int) -> Status | None:
        """SUCCESS with the target of view ``index``; None when its approach is blocked (skip_blocked),
        was tried before and failed (within d_safety of a target in ``/flie/explore/rejected``, facing
        within half the view of it: from the spot a target led nowhere, another surface still counts), or is
        a target that came up more than ``max_repeats`` times among the last ``repeat_window`` choices
        (within 2 ``position_tolerance``, facing the same way: the inspection after it is lost at the same
        place each time, and the tree would go round explore, approach, inspect, explore there, or
        through a few such places in turn).

        Blocked: the approach pose, backed off until d_safety from everything seen, is within
        ``position_tolerance`` of the vehicle while the point is farther than d_safety
        (``planning.approach.approach_blocked``).
        """
        cloud, position, seen = self.clouds[index]
        yaw, g = self.gains[index]
        poi = nearest_point(cloud, position)
        assert poi is not None
        p = self.params
        target = self._in_view(approach_pose(position, poi, p.d_safety, yaw), position, cloud, poi)
        target = back_off(target, position, seen, p.d_safety)
        if p.skip_blocked and approach_blocked(target, position, poi, p.d_safety, p.position_tolerance):
            self.blocked.add(index)
            return None
        same_way = math.radians(p.hfov_deg) / 2  # facing the same thing: within half the view
        if near_any(self.read(keys.REJECTED, None) or [], target, p.d_safety, same_way):  # tried, failed
            self.blocked.add(index)
            return None
        recent = list(self.read(keys.RECENT_CHOICES, None) or [])
        repeats = sum(near_any([chosen], target, 2.0 * p.position_tolerance, same_way) for chosen in recent)
        if p.fruitless_steps >= 0 and repeats > p.max_repeats:
            self._reject(target, f"came up {repeats} times again: the inspection is lost there each time")
            self.blocked.add(index)
            return None
        self.write(keys.TARGET, target)
        self.write(keys.LAST_CHOICE, (target, int(self.read(keys.INSPECTION_STEPS, 0)), repeats))
        self.write(keys.RECENT_CHOICES, [*recent, target][-p.repeat_window :])
        self.policy.finished(True)
        where = common.fmt_xyz(target.position)
        self.feedback_message = f"{self.policy.name}: G = {g} at yaw {math.degrees(yaw):.0f}°; target {where}"
        return Status.SUCCESS

    def _in_view(
        self, target: ViewPose, position: np.ndarray, cloud: np.ndarray, poi: np.ndarray
    ) -> ViewPose:
        """``target``, unless no structure is engaged and the part approached would be below the view from
        it (``descend_to_part``): then the pose d_safety (horizontally) from its point, on the vehicle's
        side, at the part's top (not below ``min_altitude``). A new structure is sought, and its base
        loop starts low anyway. An engaged structure's loop goes on at its level: a cluster's loop at a
        level above its low member, abandoned there, left its tower's upper levels unflown (gen901)."""
        p = self.params
        top = part_top(cloud, poi, p.d_safety)
        altitude = float(target.position[2])
        below = below_view(top, altitude, p.d_safety, p.vfov_deg, p.view_margin_deg)
        if not p.descend_to_part or not below or self.read(keys.ENGAGED, False):
            return target
        return standoff_pose(position, poi, p.d_safety, max(top, p.min_altitude), target.yaw)


class ExploreE1(_Explore):
    """E1: after losing the structure mid-inspection, sweep the forward half-space (ψ ± 90°) on the spot.

    Headings in equal steps of at most α/2 (``e1_headings``); picks the largest G. Meant for surface
    discontinuities (a broken wall): the inspection re-engages with the same structure.

    Reads/writes as the module says, plus ``/flie/engaged`` (cleared on FAILURE: the structure is
    abandoned, the next inspection starts afresh) and ``/flie/base_pose`` (which structure: after
    ``max_reengagements`` successes on the same one, E1 fails at once instead of ping-ponging between a
    lost surface and its re-approach).

    After Inspect stopped at a convex edge (``edge_check``: ``/flie/inspection/edge`` is set), the sweep
    covers only the side ahead (``edge_ahead_only``: yaw to yaw + 90°, ``e1_edge_headings``); one
    that finds nothing is not a lost structure but the end of a face: E1 then succeeds with the target
    set to that edge pose (and ``/flie/inspection/dead_end``: Inspect does not stop at that edge again),
    and the next round's inspection wraps around the edge. E1 clears the key.

    Status: RUNNING while turning and capturing; SUCCESS with ``/flie/explore/target`` set when some
    heading has G > 0 (or, after an edge check, always: the target is then the edge pose); FAILURE
    when G = 0 at every heading, on timeout or on an error.
    """

    PARAMETERS = (
        *_Explore.PARAMETERS,
        Parameter(
            "max_reengagements",
            int,
            5,
            "",
            0,
            1000,
            doc="Abandon a structure (FAILURE) after re-engaging it this many times; 0 = no limit.",
        ),
        Parameter(
            "exclude_level",
            bool,
            False,
            doc="Also ignore the surface around this loop's POIs, so the sweep finds a continuation "
            "(the far side of a gap) rather than the face just inspected.",
        ),
        Parameter(
            "level_exclude_radius",
            float,
            0.25,
            "m",
            0.0,
            20.0,
            doc="With exclude_level: horizontal radius around this loop's POIs. A POI seen from the "
            "other side of its face than this view is not excluded: the far side of a wall thinner "
            "than this radius still counts.",
        ),
        Parameter(
            "max_gap",
            float,
            0.0,
            "m",
            0.0,
            50.0,
            doc="Count only points within this horizontal distance of the loop's last POI (where the "
            "surface broke off): the widest gap E1 bridges, so it does not jump to another structure; "
            "0 = no limit.",
        ),
        Parameter(
            "edge_ahead_only",
            bool,
            True,
            doc="After Inspect stopped at a convex edge, sweep only the side the loop travels towards "
            "(yaw to yaw + 90°, e1_edge_headings): a face's continuation lies beyond its edge, behind is "
            "the face just inspected. False: the whole forward half-space, as when the structure is lost.",
        ),
    )
    READS = (*_Explore.READS, keys.BASE_POSE, keys.INSPECTION_LEVEL_POIS, keys.INSPECTION_LEVEL_VIEWS)
    WRITES = (*_Explore.WRITES, keys.ENGAGED, keys.INSPECTION_EDGE, keys.INSPECTION_DEAD_END)

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(self._policy, name=name, remappings=remappings, **parameters)
        self._structure: ViewPose | None = None  # the base pose of the structure re-engaged
        self._reengaged = 0  # successes on it so far
        self._edge: ViewPose | None = None  # where Inspect stopped at a convex edge, if it did
        self._resumed = False  # nothing beyond that edge: the target is the edge pose

    def _policy(self) -> Policy:
        """Headings about the current yaw; less the face just inspected and beyond the widest gap."""
        return Policy(
            "E1",
            sweep=self._sweep,
            excluded=self._finished_structures,
            narrow=self._continuation,
            finished=self._finished,
            started=self._started,
            resumed=self._resumed_at_edge,
        )

    def _sweep(self, state: VehicleState) -> Sweep:
        """The forward half-space; after an edge stop (with ``edge_ahead_only``) only its side ahead."""
        at_edge = self.params.edge_ahead_only and self.read(keys.INSPECTION_EDGE, None) is not None
        return _turning(e1_edge_headings if at_edge else e1_headings, self.params.hfov_deg)(state)

    def _started(self) -> str | None:
        """Count re-engagements per structure (identified by its base pose) and note whether Inspect
        stopped at an edge; past ``max_reengagements`` the structure is abandoned at once."""
        base = self.read(keys.BASE_POSE, None)
        if base is not self._structure:
            self._structure, self._reengaged = base, 0
        self._edge = self.read(keys.INSPECTION_EDGE, None)  # Inspect stopped at a convex edge
        self._resumed = False
        limit = self.params.max_reengagements
        if not (limit and self._reengaged >= limit):
            return None
        self._edge = None  # abandoned, not resumed
        return f"E1: re-engaged this structure {self._reengaged} times; abandoning it"

    def _resumed_at_edge(self) -> str | None:
        return "; no continuation: back to the edge to wrap around it" if self._resumed else None

    def _continuation(self, cloud: np.ndarray, position: np.ndarray) -> np.ndarray:
        """``cloud`` less the surface of the loop in progress with ``exclude_level``, within ``max_gap``
        of its last POI (``planning.exclusion.continuation``)."""
        p = self.params
        level_pois = self.read(keys.INSPECTION_LEVEL_POIS, []) or []
        level_views = self.read(keys.INSPECTION_LEVEL_VIEWS, []) or []
        radius = p.level_exclude_radius if p.exclude_level else None
        return continuation(cloud, position, level_pois, level_views, radius, p.max_gap)

    def _finished(self, found: bool) -> None:
        """Abandon the engaged structure when nothing was found, unless Inspect stopped at an edge.

        After an edge check (``/flie/inspection/edge``) nothing beyond the edge means the surface
        simply turns there (a wall's end): the target becomes the pose Inspect stopped at, so the
        next round resumes the inspection and wraps around the edge.
        """
        self.write(keys.INSPECTION_EDGE, None)
        if found:
            self._reengaged += 1
        if not found and self._edge is not None:
            self.write(keys.TARGET, self._edge)
            self.write(keys.INSPECTION_DEAD_END, self._edge)
            self._resumed = True
            return
        if not found:
            self.write(keys.ENGAGED, False)


class ExploreE2(_Explore):
    """E2: a full turn on the spot in m = round(2π/α) equal steps (``e2_headings``); picks the largest G.

    Status: RUNNING while turning and capturing; SUCCESS with ``/flie/explore/target`` set when some
    heading has G > 0; FAILURE when G = 0 at every heading, on timeout or on an error.
    """

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(self._policy, name=name, remappings=remappings, **parameters)

    def _policy(self) -> Policy:
        """Headings of a full turn at the current position."""
        return Policy(
            "E2", sweep=_turning(e2_headings, self.params.hfov_deg), excluded=self._finished_structures
        )


class ExploreE3(_Explore):
    """E3: backtrack through ξ_insp (the base loop) in reverse, each view turned by π to look outward.

    Stops at the first view whose cloud, without the points near inspected structures (``exclude_radius``
    around their POIs, horizontally: finished structures in ``/flie/inspected/pois`` and the one whose
    loop is backtracked in ``/flie/inspection/pois``), has G > 0. Then come the poses an earlier E3 did
    not get to (``/flie/explore/backtrack``). Empties ``/flie/inspection/poses`` and leaves in
    ``/flie/explore/backtrack`` the poses it did not get to (none when it found nothing): when the target
    found leads nowhere, the next E3 goes on from the next pose, even after the inspection it started
    replaced ξ_insp.

    The leftover poses come after ξ_insp, reached along the flown path in turn: they are an earlier
    structure's, whose loop the inspection since did not replace, and a structure seen only from there is
    never found otherwise (held-out gen927: a wall 2.4 m beyond the first structure's far side). Kept
    until an E3 gets to them. Of either loop E3 backtracks one pose every ``backtrack_spacing`` (1 m),
    not each of the base loop's (0.3-0.4 m apart: views 86° wide overlap by 80%): an E3 took 130-200 s
    of a cluster's missions, which timed out.

    The first view (the base loop's last pose) is reached along the flown path (``/flie/trail`` and
    ξ_insp itself, ``planning.trail.route_along``), not straight from wherever the vehicle is: after a
    loop cut short that pose is on the far side of the structure. The route's waypoints are flown
    through without scoring.

    Each outward view is flown ``backtrack_margin`` (0.3 m) farther out than the stored pose, along its
    outward heading: E3 comes after the whole inspection, so the pose estimate may have drifted since the
    base loop (the target is 0.1 m/min; the shipped single-structure mission reaches E3 after ~2.5 min,
    and under that drift its closest pass fell to 0.47 m), and an outward view needs no standoff.

    With ``reanchor``, each stored pose is first visited facing the structure: the standoff to the nearest
    point is measured and corrected to ``d_safety`` (the correction carries over to the later poses),
    then the view turns outward. This bounds the effect of pose drift accumulated since the base loop
    on the only stored poses the method flies back to, at one extra frame and half turn per view.

    Status: RUNNING while flying and capturing; SUCCESS with ``/flie/explore/target`` set at the first view
    with G > 0; FAILURE when there is nothing to backtrack, when G = 0 at every view, on timeout or on
    an error.
    """

    PARAMETERS = (
        *_Explore.PARAMETERS,
        Parameter(
            "reanchor",
            bool,
            False,
            doc="Before each outward view, face the structure and correct the standoff (against pose drift).",
        ),
        Parameter(
            "backtrack_margin",
            float,
            0.3,
            "m",
            0.0,
            5.0,
            doc="Fly each outward view this much farther from the structure than the stored pose: the "
            "poses are as old as the inspection (drift since: 0.1 m/min for ~3 min), and looking outward "
            "needs no standoff.",
        ),
        Parameter(
            "backtrack_spacing",
            float,
            1.0,
            "m",
            0.0,
            50.0,
            doc="Backtrack one pose every this far along a loop (ξ_insp, then the poses an earlier E3 left "
            "over): outward views α wide, d apart, leave no gap beyond d / (2 tan(α/2)) of them (0.54 m "
            "at 1 m, 86°), where the base loop's poses are 0.3-0.4 m apart; 0 = every pose (the paper's).",
        ),
        *common.ROUTE,
    )
    READS = (*_Explore.READS, keys.INSPECTION_POIS, keys.INSPECTION_LEVEL, keys.TRAIL)
    WRITES = (*_Explore.WRITES, keys.INSPECTION_POSES, keys.BACKTRACK, keys.OPEN_PARTS)

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(self._policy, name=name, remappings=remappings, **parameters)
        self._sources: list[int | None] = []  # per view: its pose's index in _stored() (None: transit)

    def _policy(self) -> Policy:
        """Backtrack the base loop, less it and the finished structures; forget it when done."""
        return Policy(
            "E3",
            sweep=self._backtrack,
            excluded=self._backtracked,
            finished=self._consume,
            first_hit=True,
        )

    def _stored(self) -> list[ViewPose]:
        """What is left to backtrack, in base-loop order: the poses an earlier E3 did not get to, then
        ξ_insp (backtracked first)."""
        return [*(self.read(keys.BACKTRACK, []) or []), *(self.read(keys.INSPECTION_POSES, []) or [])]

    def _consume(self, found: bool) -> None:
        """Keep the poses not backtracked yet (none when nothing was found) for the next E3. If the
        target leads nowhere (the approach fails, or the inspection there is lost at once), the next E3
        goes on from the next pose instead of having nothing left: a structure farther along the loop
        was still to be seen (held-out gen907 and gen934 each missed one that way)."""
        source = self._sources[self.index] if found else None
        self.write(keys.BACKTRACK, self._stored()[: source or 0])
        self.write(keys.INSPECTION_POSES, [])

    def _backtracked(self) -> np.ndarray:
        """Finished structures and the structure whose loop is backtracked (even if unfinished), less
        what its higher loops took in outside its base loop (a neighbour: ``planning.levels.inside_loop``,
        as a finished inspection leaves it out). Held-out gen909: the loop round two blocks took in a
        wall at its second level and was lost at its third; E3 left the wall out with the blocks and
        the mission ended with its foot and top unseen."""
        finished = np.asarray(self.read(keys.INSPECTED_POIS, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        current = np.asarray(self.read(keys.INSPECTION_POIS, []) or np.zeros((0, 3)), dtype=float).reshape(
            -1, 3
        )
        if int(self.read(keys.INSPECTION_LEVEL, 0)) > 0:  # the base loop went round: higher loops exist
            current = current[inside_loop(current, positions(self.read(keys.INSPECTION_POSES, []) or []))]
        return np.vstack([finished, current])

    def _backtrack(self, state: VehicleState) -> Sweep:
        """The views back at the parts the inspection left open (``open_part_views``, then forgotten),
        ξ_insp, then the leftover poses (``backtrack_spacing`` apart): each reached along the flown path,
        the backtracking poses each preceded by a re-anchoring view facing the structure if asked. A view
        back at an open part keeps every pose for the next E3: what it finds replaces ξ_insp."""
        p = self.params
        rest = list(self.read(keys.BACKTRACK, []) or [])
        loop = list(self.read(keys.INSPECTION_POSES, []) or [])
        open_pois = self.read(keys.OPEN_PARTS, None)
        inward = [] if open_pois is None else open_part_views(loop, open_pois, p.backtrack_spacing)
        self.write(keys.OPEN_PARTS, None)
        here, yaw = np.asarray(state.position, dtype=float), state.yaw
        sweeps, self._sources = [], []
        for view in inward:
            transit = self._route(here, yaw, loop, view)
            sweeps.append(backtrack_sweep(transit, [view], False))
            self._sources += [None] * len(transit) + [len(rest) + len(loop)]
            here, yaw = view.position, view.yaw
        ours, kept = spaced(loop, p.backtrack_spacing), spaced(rest, p.backtrack_spacing)
        parts = [([loop[i] for i in ours], [len(rest) + i for i in ours]), ([rest[i] for i in kept], kept)]
        per_pose = 2 if p.reanchor else 1
        for poses, sources in parts:
            if not poses:
                continue
            views = backtrack_views(poses, p.backtrack_margin, p.reanchor)
            at_pose = backtrack_views(poses, 0.0, p.reanchor)  # a refused view's fallback: no margin
            fallbacks = [None if p.reanchor and k % 2 == 0 else v for k, v in enumerate(at_pose)]
            transit = self._route(here, yaw, poses, views[0])
            sweeps.append(backtrack_sweep(transit, views, p.reanchor, fallbacks))
            self._sources += [None] * len(transit) + [k for k in reversed(sources) for _ in range(per_pose)]
            here, yaw = views[-1].position, views[-1].yaw
        return joined(sweeps)

    def _route(self, here: np.ndarray, yaw: float, stored: list[ViewPose], first: ViewPose) -> list[ViewPose]:
        """Waypoints along the flown path (``/flie/trail`` and the ``stored`` loop poses) from ``here``
        to the first view."""
        trail = self.read(keys.TRAIL, None)
        loop = positions(stored)
        paths = [loop] if trail is None else [np.asarray(trail, dtype=float), loop]
        p = self.params
        return backtrack_route(paths, here, yaw, first, p.link_radius, p.route_tolerance)


class RejectTarget(FlieBehaviour):
    """After a failed approach: remember its target so that exploration chooses another, and go on.

    The FLIE round is explore, then approach (``GoTo`` on ``/flie/explore/target``). When the approach
    fails (the safety layer finds no route, a reactive stop, a timeout), ending the round would end the
    mission as if nothing were left to find. This behaviour, the approach's fallback, appends the target
    to ``/flie/explore/rejected`` and clears it: the next round explores again from where the vehicle is,
    and every policy skips views whose target is within d_safety of a rejected one.

    Reads/writes: ``/flie/explore/target``, ``/flie/explore/rejected``.

    Status: SUCCESS when a target was rejected (the round ends; the next explores again); FAILURE when
    there is no target, or after ``max_rejections`` (the mission then ends as when nothing is found).
    """

    PARAMETERS = (
        Parameter(
            "max_rejections",
            int,
            6,
            "targets",
            0,
            1000,
            doc="Give up (FAILURE) once this many targets were rejected in the mission; 0 = never reject.",
        ),
    )
    READS = (keys.TARGET, keys.REJECTED)
    WRITES = (keys.TARGET, keys.REJECTED)
    NEEDS_BACKEND = False

    def update(self) -> Status:
        """Reject the target, or fail."""
        target = self.read(keys.TARGET, None)
        rejected = list(self.read(keys.REJECTED, None) or [])
        if target is None:
            self.feedback_message = "no target to reject"
            return Status.FAILURE
        if len(rejected) >= self.params.max_rejections:
            self.feedback_message = f"{len(rejected)} targets rejected already: giving up"
            return Status.FAILURE
        self.write(keys.REJECTED, [*rejected, target])
        self.write(keys.TARGET, None)
        self.feedback_message = (
            f"approach to {common.fmt_xyz(target.position)} failed; target {len(rejected) + 1} of at most "
            f"{self.params.max_rejections} rejected: exploring again"
        )
        return Status.SUCCESS
