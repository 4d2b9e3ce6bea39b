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
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from flie_bt.backends.base import FlightState, ReferenceRefusedError
from flie_bt.behaviours import common, keys
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.cloud import FilterParams, cluster_points, filter_frame, nearest_point
from flie_bt.planning.exploration import best_index, e1_headings, e2_headings, e3_poses, gain
from flie_bt.planning.inspection import ViewPose
from flie_bt.planning.trail import route_along, route_poses


class _Explore(FlieBehaviour):
    """Shared machinery: fly through views, capture, score, choose, publish the target."""

    POLICY = ""
    FIRST_HIT = False  # stop at the first view with G > 0 (E3) instead of sweeping all (E1, E2)
    PARAMETERS = (
        common.HFOV,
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
        common.EXCLUDE_RADIUS,
        *common.MOTION,
    )
    READS = (keys.POSE, keys.FRAME_SEQ, keys.FRAME, keys.CAPTURE_POSE, keys.INSPECTED_POIS, keys.REJECTED)
    WRITES = (keys.FRAME_REQUEST, keys.GAINS, keys.TARGET, keys.PHASE, keys.REFERENCE)

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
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

    # -- to override ----------------------------------------------------------------------------------
    def views(self, state: object) -> list[ViewPose]:
        """The views to fly through, from the vehicle state at initialise."""
        raise NotImplementedError

    def finished(self, found: bool) -> None:
        """Hook called once with the outcome (E1 clears ``engaged``, E3 empties ξ_insp)."""

    # -- lifecycle -------------------------------------------------------------------------------------
    def initialise(self) -> None:
        """Plan the views and fly to the first."""
        state = self.pose()
        self.plan = self.views(state)
        self.gains: list[tuple[float, int]] = []
        self.clouds: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # scored, position, whole view
        self._view_cloud = np.zeros((0, 3))  # the last scored view's whole cloud (set by _score)
        self.index = 0
        self.refused = 0  # views skipped: the safety layer refused them
        self.blocked: set[int] = set()  # views whose approach is blocked (skip_blocked)
        self.capturing = False
        self.offset = np.zeros(3)  # drift correction learnt by re-anchoring (E3), added to later views
        self.write(keys.PHASE, self.POLICY)
        self.write(keys.GAINS, [])
        self.write(keys.TARGET, None)
        if self.plan:
            self._fly_view()

    anchors: frozenset[int] = frozenset()  # indices of views that re-anchor instead of scoring (E3)
    transits: frozenset[int] = frozenset()  # indices of views only flown through on the way (E3)

    def _view(self, index: int) -> ViewPose:
        view = self.plan[index]
        return ViewPose(view.position + self.offset, view.yaw)

    def _fly_view(self) -> None:
        """Head for the current view; one the safety layer refuses (no safe route to it: E3's
        backtracking past a structure seen since) is skipped, and the next is tried."""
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
                self.refused += 1
                self.logger.warning(f"{self.POLICY} view {self.index + 1} skipped: {refusal}")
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
        if poi is None:
            return "nothing to re-anchor on"
        offset = np.asarray(poi, dtype=float)[:2] - position[:2]
        distance = float(np.linalg.norm(offset))
        if distance < 1e-6:
            return "nothing to re-anchor on"
        correction = offset / distance * (distance - self.params.d_safety)
        self.offset[:2] += correction
        return f"re-anchored: standoff {distance:.2f} m, correction {float(np.linalg.norm(correction)):.2f} m"

    def update(self) -> Status:
        """Turn/fly, capture, score; choose when done."""
        assert self.backend is not None
        if not self.plan:
            self.finished(False)
            self.feedback_message = f"{self.POLICY}: no views to explore"
            return Status.FAILURE
        if self.index >= len(self.plan):  # the views left were refused
            return self._conclude()
        view = self._view(self.index)
        label = f"{self.POLICY} view {self.index + 1}/{len(self.plan)} (yaw {math.degrees(view.yaw):.0f}°)"
        if not self.capturing:
            state = self.pose()
            if state.flight_state == FlightState.FAILED:
                self.feedback_message = "vehicle failed"
                return Status.FAILURE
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
                self.finished(False)
                self.feedback_message = f"{label}: not reached in {elapsed:.1f} s"
                return Status.FAILURE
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
        cloud, position = self._score()
        cloud = cluster_points(cloud, self.params.cluster_radius, self.params.min_cluster)
        g = gain(cloud)
        g = g if g >= self.params.min_gain else 0
        self.gains.append((float(view.yaw), g))
        self.clouds.append((cloud, position, self._view_cloud))
        self.write(keys.GAINS, list(self.gains))
        if self.FIRST_HIT and g > 0:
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
        self.finished(False)
        blocked = f" ({len(self.blocked)} blocked)" if self.blocked else ""
        refused = f" ({self.refused} refused by the safety layer)" if self.refused else ""
        self.feedback_message = f"{self.POLICY}: G = 0 in all {len(self.gains)} views{blocked}{refused}"
        return Status.FAILURE

    def _rejected(self, target: ViewPose) -> bool:
        """Was an approach to about ``target`` tried and failed (``/flie/explore/rejected``)?"""
        here = np.asarray(target.position, dtype=float)
        return any(
            float(np.linalg.norm(np.asarray(r.position, dtype=float) - here)) < self.params.d_safety
            for r in self.read(keys.REJECTED, None) or []
        )

    def excluded(self) -> np.ndarray | None:
        """POIs whose surroundings do not count for G (finished structures)."""
        return self.read(keys.INSPECTED_POIS, None)

    def _score(self) -> tuple[np.ndarray, np.ndarray]:
        frame = self.read(keys.FRAME)
        capture = self.read(keys.CAPTURE_POSE)
        position = np.asarray(capture.position, dtype=float)
        if frame is None:
            self._view_cloud = np.zeros((0, 3))
            return np.zeros((0, 3)), position
        cloud = filter_frame(frame.depth, frame.intrinsics, frame.T_world_optical, self.filter_params)
        # everything seen, excluded or not, and what the safety layer saw near: the approach clears it all
        obstacles = frame.obstacles if frame.obstacles is not None else np.zeros((0, 3))
        self._view_cloud = np.vstack([cloud, np.asarray(obstacles, dtype=float).reshape(-1, 3)])
        cloud = common.exclude_near(cloud, self.excluded(), self.params.exclude_radius)
        return cloud, position

    def _choose(self, index: int) -> Status | None:
        """SUCCESS with the target of view ``index``; None when its approach is blocked (skip_blocked)
        or was tried before and failed (within d_safety of a target in ``/flie/explore/rejected``).

        Blocked: the approach pose, backed off until d_safety from everything seen, is within
        ``position_tolerance`` of the vehicle while the point is farther than d_safety. Flying there
        changes nothing, and the StructureInView that follows (shorter range, narrower) need not see
        the point: the tree would loop explore -> approach (0 m) -> nothing in view -> explore.
        """
        cloud, position, seen = self.clouds[index]
        yaw, g = self.gains[index]
        poi = nearest_point(cloud, position)
        assert poi is not None
        target = common.approach_pose(position, poi, self.params.d_safety, yaw)
        target = common.back_off(target, position, seen, self.params.d_safety)
        tolerance = self.params.position_tolerance
        moved = float(np.linalg.norm(np.asarray(target.position) - position))
        reach = float(np.linalg.norm(np.asarray(poi)[:2] - position[:2]))
        if self.params.skip_blocked and moved < tolerance and reach > self.params.d_safety + tolerance:
            self.blocked.add(index)
            return None
        if self._rejected(target):
            self.blocked.add(index)
            return None
        self.write(keys.TARGET, target)
        self.finished(True)
        where = common.fmt_xyz(target.position)
        self.feedback_message = f"{self.POLICY}: G = {g} at yaw {math.degrees(yaw):.0f}°; target {where}"
        return Status.SUCCESS


class ExploreE1(_Explore):
    """E1: after losing the structure mid-inspection, sweep the forward half-space (ψ ± 90°) on the spot.

    Headings in equal steps of at most α/2 (``e1_headings``); picks the largest G. Meant for surface
    discontinuities (a broken wall): the inspection re-engages with the same structure.

    Reads/writes as the module says, plus ``/flie/engaged`` (cleared on FAILURE: the structure is
    abandoned, the next inspection starts afresh) and ``/flie/base_pose`` (which structure: after
    ``max_reengagements`` successes on the same one, E1 fails at once instead of ping-ponging between a
    lost surface and its re-approach).

    After Inspect stopped at a convex edge (``edge_check``: ``/flie/inspection/edge`` is set), a sweep
    that finds nothing is not a lost structure but the end of a face: E1 then succeeds with the target
    set to that edge pose, and the next round's inspection wraps around the edge. E1 clears the key.

    Status: RUNNING while turning and capturing; SUCCESS with ``/flie/explore/target`` set when some
    heading has G > 0 (or, after an edge check, always: the target is then the edge pose); FAILURE
    when G = 0 at every heading, on timeout or on an error.
    """

    POLICY = "E1"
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
    )
    READS = (*_Explore.READS, keys.BASE_POSE, keys.INSPECTION_LEVEL_POIS, keys.INSPECTION_LEVEL_VIEWS)
    WRITES = (*_Explore.WRITES, keys.ENGAGED, keys.INSPECTION_EDGE)

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(name=name, remappings=remappings, **parameters)
        self._structure: ViewPose | None = None  # the base pose of the structure re-engaged
        self._reengaged = 0  # successes on it so far

    def initialise(self) -> None:
        """Count re-engagements per structure (identified by its base pose), then plan the sweep."""
        base = self.read(keys.BASE_POSE, None)
        if base is not self._structure:
            self._structure, self._reengaged = base, 0
        self._edge = self.read(keys.INSPECTION_EDGE, None)  # Inspect stopped at a convex edge
        self._resumed = False
        super().initialise()
        limit = self.params.max_reengagements
        if limit and self._reengaged >= limit:
            self.plan = []  # update() fails at once

    def update(self) -> Status:
        """As _Explore.update, with the re-engagement limit and the return to a checked edge."""
        limit = self.params.max_reengagements
        if limit and self._reengaged >= limit:
            self._edge = None
            self.finished(False)
            self.feedback_message = f"E1: re-engaged this structure {self._reengaged} times; abandoning it"
            return Status.FAILURE
        status = super().update()
        if status == Status.SUCCESS:
            self._reengaged += 1
        elif status == Status.FAILURE and self._resumed:
            self.feedback_message += "; no continuation: back to the edge to wrap around it"
            return Status.SUCCESS
        return status

    def _score(self) -> tuple[np.ndarray, np.ndarray]:
        """As _Explore._score, less the surface of the loop in progress with ``exclude_level``."""
        cloud, position = super()._score()
        level = np.asarray(self.read(keys.INSPECTION_LEVEL_POIS, []) or [], dtype=float).reshape(-1, 3)
        if self.params.exclude_level:
            views = np.asarray(self.read(keys.INSPECTION_LEVEL_VIEWS, []) or [], dtype=float).reshape(-1, 3)
            faced = common.facing_pois(level, views, position) if len(views) == len(level) else level
            cloud = common.exclude_near(cloud, faced, self.params.level_exclude_radius)
        if self.params.max_gap > 0 and len(level) and len(cloud):
            reach = np.linalg.norm(cloud[:, :2] - level[-1, :2], axis=1)
            cloud = cloud[reach <= self.params.max_gap]
        return cloud, position

    def views(self, state: object) -> list[ViewPose]:
        """Headings about the current yaw, at the current position."""
        p = np.asarray(state.position, dtype=float)  # type: ignore[attr-defined]
        return [ViewPose(p, float(y)) for y in e1_headings(state.yaw, math.radians(self.params.hfov_deg))]  # type: ignore[attr-defined]

    def finished(self, found: bool) -> None:
        """Abandon the engaged structure when nothing was found, unless Inspect stopped at an edge.

        After an edge check (``/flie/inspection/edge``) nothing beyond the edge means the surface
        simply turns there (a wall's end): the target becomes the pose Inspect stopped at, so the
        next round resumes the inspection and wraps around the edge.
        """
        self.write(keys.INSPECTION_EDGE, None)
        if not found and self._edge is not None:
            self.write(keys.TARGET, self._edge)
            self._resumed = True
            return
        if not found:
            self.write(keys.ENGAGED, False)


class ExploreE2(_Explore):
    """E2: a full turn on the spot in m = round(2π/α) equal steps (``e2_headings``); picks the largest G.

    Status: RUNNING while turning and capturing; SUCCESS with ``/flie/explore/target`` set when some
    heading has G > 0; FAILURE when G = 0 at every heading, on timeout or on an error.
    """

    POLICY = "E2"

    def views(self, state: object) -> list[ViewPose]:
        """Headings of a full turn at the current position."""
        p = np.asarray(state.position, dtype=float)  # type: ignore[attr-defined]
        return [ViewPose(p, float(y)) for y in e2_headings(state.yaw, math.radians(self.params.hfov_deg))]  # type: ignore[attr-defined]


class ExploreE3(_Explore):
    """E3: backtrack through ξ_insp (the base loop) in reverse, each view turned by π to look outward.

    Stops at the first view whose cloud, without the points near inspected structures (``exclude_radius``
    around their POIs, horizontally: finished structures in ``/flie/inspected/pois`` and the one whose
    loop is backtracked in ``/flie/inspection/pois``), has G > 0. Empties ``/flie/inspection/poses``
    when done, so a second E3 in the same round has nothing left to backtrack.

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
    with G > 0; FAILURE when ξ_insp is empty, when G = 0 at every view, on timeout or on an error.
    """

    POLICY = "E3"
    FIRST_HIT = True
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
        *common.ROUTE,
    )
    READS = (*_Explore.READS, keys.INSPECTION_POIS, keys.TRAIL)
    WRITES = (*_Explore.WRITES, keys.INSPECTION_POSES)

    def excluded(self) -> np.ndarray | None:
        """Finished structures and the structure whose loop is backtracked (even if unfinished)."""
        finished = np.asarray(self.read(keys.INSPECTED_POIS, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        current = np.asarray(self.read(keys.INSPECTION_POIS, []) or np.zeros((0, 3)), dtype=float).reshape(
            -1, 3
        )
        return np.vstack([finished, current])

    def views(self, state: object) -> list[ViewPose]:
        """The route along the flown path, then the backtracking poses (each preceded by a re-anchoring
        view facing the structure if asked)."""
        stored = list(self.read(keys.INSPECTION_POSES, []) or [])
        outward = e3_poses(stored, self.params.backtrack_margin)
        views: list[ViewPose] = []
        if not self.params.reanchor:
            views = outward
        else:
            for facing, away in zip(reversed(stored), outward, strict=True):
                views += [ViewPose(facing.position, facing.yaw), away]
        transit = self._route(state, views[0]) if views else []
        self.transits = frozenset(range(len(transit)))
        anchors = range(0, len(views), 2) if self.params.reanchor else ()  # the facing views
        self.anchors = frozenset(len(transit) + i for i in anchors)
        return transit + views

    def _route(self, state: object, first: ViewPose) -> list[ViewPose]:
        """Waypoints along the flown path from the vehicle to the first view (that view excluded)."""
        trail = self.read(keys.TRAIL, None)
        loop = np.array([pose.position for pose in self.read(keys.INSPECTION_POSES, [])]).reshape(-1, 3)
        paths = [loop] if trail is None else [np.asarray(trail, dtype=float), loop]
        here = np.asarray(state.position, dtype=float)  # type: ignore[attr-defined]
        p = self.params
        waypoints = route_along(paths, here, first.position, p.link_radius, p.route_tolerance)
        return route_poses(waypoints, state.yaw, first.yaw)[:-1]  # type: ignore[attr-defined]

    def finished(self, found: bool) -> None:
        """The base loop has been backtracked: forget it."""
        self.write(keys.INSPECTION_POSES, [])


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
