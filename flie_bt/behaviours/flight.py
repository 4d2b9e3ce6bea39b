"""Flight primitives: TakeOff, GoTo, ReturnToBase, Land.

Each sends its command once (in ``initialise``) and then watches the gathered pose in ``update``:
RUNNING while under way, SUCCESS when there (within tolerance for ``settle_time``), FAILURE on timeout,
on a vehicle failure, or when the backend raises.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from py_trees.common import Access, Status

from flie_bt import keys
from flie_bt.behaviours import common, formatting
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter, ParameterError
from flie_bt.planning.inspection import ViewPose
from flie_bt.planning.trail import route_along, route_poses
from flie_bt.platform import FlightState, ReferenceRefusedError


def _as_pose(value: Any, fallback_yaw: float) -> ViewPose | None:
    """A ViewPose from a blackboard value: a ViewPose, a Reference, a VehicleState, or [x, y, z(, yaw)]."""
    if value is None:
        return None
    if hasattr(value, "position") and hasattr(value, "yaw"):
        return ViewPose(position=np.asarray(value.position, dtype=float), yaw=float(value.yaw))
    items = np.asarray(value, dtype=float).reshape(-1)
    if items.size == 3:
        return ViewPose(position=items, yaw=fallback_yaw)
    if items.size == 4:
        return ViewPose(position=items[:3], yaw=float(items[3]))
    raise TypeError(f"cannot read a pose from {value!r}")


class TakeOff(FlieBehaviour):
    """Arm if needed and climb to ``altitude``; record the home pose.

    Writes: ``/flie/home`` (ViewPose above the take-off point at ``altitude``), ``/flie/outcome`` ('').

    Status: RUNNING while climbing; SUCCESS when flying within ``position_tolerance`` of the altitude for
    ``settle_time`` (at once if already flying there); FAILURE on timeout, vehicle failure, or a backend
    error (e.g. refused arming).
    """

    PARAMETERS = (
        Parameter("altitude", float, 1.0, "m", 0.1, 500.0, doc="Take-off altitude above the ground."),
        common.POSITION_TOLERANCE,
        common.SETTLE_TIME,
        common.TIMEOUT,
    )
    READS = (keys.POSE,)
    WRITES = (keys.HOME, keys.OUTCOME)

    def initialise(self) -> None:
        """Arm and command the climb."""
        assert self.backend is not None
        state = self.backend.state()
        self._start = self.backend.time()
        home = np.array([state.position[0], state.position[1], self.params.altitude])
        self.write(keys.HOME, ViewPose(position=home, yaw=state.yaw))
        self.write(keys.OUTCOME, "")
        self._within_since: float | None = None
        if state.flight_state in (FlightState.DISARMED, FlightState.LANDED):
            self.backend.arm()
            self.backend.takeoff(self.params.altitude)
        elif state.flight_state == FlightState.LANDING:
            raise RuntimeError("cannot take off while landing")

    def update(self) -> Status:
        """Watch the climb."""
        assert self.backend is not None
        state = self.pose()
        error = abs(float(state.position[2]) - self.params.altitude)
        if state.flight_state == FlightState.FAILED:
            self.feedback_message = "vehicle failed during take-off"
            return Status.FAILURE
        if state.flight_state == FlightState.FLYING and error <= self.params.position_tolerance:
            if self._within_since is None:
                self._within_since = state.stamp
            if state.stamp - self._within_since >= self.params.settle_time - 1e-9:
                self.feedback_message = f"flying at {state.position[2]:.2f} m"
                return Status.SUCCESS
        else:
            self._within_since = None
        elapsed = self.backend.time() - self._start
        if self.params.timeout and elapsed > self.params.timeout:
            self.feedback_message = f"altitude {self.params.altitude:.2f} m not reached in {elapsed:.1f} s"
            return Status.FAILURE
        self.feedback_message = f"climbing: {state.position[2]:.2f} of {self.params.altitude:.2f} m"
        return Status.RUNNING


class GoTo(FlieBehaviour):
    """Fly to a pose given literally (``position``, ``yaw``) or read from a blackboard ``key``.

    Reads: ``/flie/pose``; the ``key`` (a ViewPose / Reference / [x, y, z(, yaw)]), e.g.
    ``/flie/explore/target`` to approach what exploration found. ``yaw`` null keeps the current heading
    (or the key's yaw).

    Status: RUNNING while flying; SUCCESS when within tolerances for ``settle_time``; FAILURE when the key
    holds no pose, on timeout, or on a backend error.
    """

    PARAMETERS = (
        Parameter("position", tuple, None, "m", length=3, doc="Literal target [x, y, z] (world ENU)."),
        Parameter("yaw", float, None, "rad", -2 * math.pi, 2 * math.pi, doc="Target yaw; null keeps it."),
        Parameter("key", str, "", doc="Blackboard key holding the target pose (instead of `position`)."),
        *common.MOTION,
    )
    READS = (keys.POSE,)
    WRITES = (keys.REFERENCE,)

    def __init__(
        self,
        name: str | None = None,
        remappings: Mapping[str, str] | None = None,
        **parameters: Any,
    ) -> None:
        super().__init__(name=name, remappings=remappings, **parameters)
        key = self._target_key()
        if not key and self.params.position is None:
            raise ParameterError(f"{type(self).__name__}: give either 'position' or 'key'", "position", "")
        if key and self.params.position is not None:
            raise ParameterError(f"{type(self).__name__}: give 'position' or 'key', not both", "key", "")
        self._key = keys.absolute(key) if key else ""
        if key:
            self.blackboard.register_key(
                key=self._key, access=Access.READ, remap_to=self.remappings.get(self._key)
            )
        self.arrival = Arrival(
            self.params.position_tolerance, self.params.yaw_tolerance, self.params.settle_time
        )

    def dynamic_keys(self) -> tuple[str, ...]:
        """The target ``key``, so it can be remapped."""
        return (keys.absolute(self.params.key),) if self.params.key else ()

    def _target_key(self) -> str:
        return self.params.key

    def _target(self) -> ViewPose | None:
        """The pose to fly to (None when the key holds none)."""
        state = self.pose()
        if not self._target_key():
            yaw = state.yaw if self.params.yaw is None else self.params.yaw
            return ViewPose(position=np.asarray(self.params.position), yaw=yaw)
        try:
            value = self.blackboard.get(self._key)
        except KeyError:
            return None
        target = _as_pose(value, state.yaw)
        if target is not None and self.params.yaw is not None:
            target = ViewPose(target.position, self.params.yaw)
        return target

    def initialise(self) -> None:
        """Resolve the target and send the reference."""
        assert self.backend is not None
        self.arrival.reset()
        self._start = self.backend.time()
        self.target = self._target()
        if self.target is not None:
            self.send(self.target.position, self.target.yaw)

    def update(self) -> Status:
        """Watch the approach."""
        assert self.backend is not None
        if self.target is None:
            self.feedback_message = f"no target pose on '{self.storage_name(keys.Key(self._key, '', ''))}'"
            return Status.FAILURE
        state = self.pose()
        if state.flight_state == FlightState.FAILED:
            self.feedback_message = "vehicle failed"
            return Status.FAILURE
        if self.arrival.update(state, self.target.position, self.target.yaw):
            self.feedback_message = f"reached {formatting.pose(self.target.position, self.target.yaw)}"
            return Status.SUCCESS
        elapsed = self.backend.time() - self._start
        if self.params.timeout and elapsed > self.params.timeout:
            self.feedback_message = f"{common.fmt_xyz(self.target.position)} not reached in {elapsed:.1f} s"
            return Status.FAILURE
        dp, dy = self.arrival.errors(state, self.target.position, self.target.yaw)
        self.feedback_message = (
            f"to {formatting.pose(self.target.position, self.target.yaw)}: {dp:.2f} m, "
            f"{formatting.degrees(dy)} to go"
        )
        return Status.RUNNING


class ReturnToBase(FlieBehaviour):
    """Fly back to the first pose of the base inspection loop (or home if nothing was inspected), or,
    with ``goal: home``, to the take-off point (the pose TakeOff recorded: above it at the take-off
    altitude), where the Land that follows lands.

    With ``along_trail`` the route follows the flown path (``/flie/trail``, recorded by GatherPose;
    ``planning.trail.route_along``): space the vehicle has flown through is free, so the way back never
    crosses what it flew round. Each leg longer than 0.3 m faces the way it goes. Without a trail the
    rule below applies.

    The inspection ends at the top level, possibly on the far side of the structure, so a straight line
    back could cut through it. When the straight path passes (horizontally) closer than ``clearance`` to
    a POI of an inspected structure, or when no POIs are known, the vehicle climbs ``transit_climb``
    above the higher of its current and the base altitude, crosses at that height and descends onto the
    base pose. A clear path, or ``transit_climb`` 0, is flown straight.

    Reads: ``/flie/pose``, ``/flie/base_pose``, ``/flie/home``, ``/flie/inspection/pois``,
    ``/flie/inspected/pois``, ``/flie/trail``. Writes: ``/flie/reference``.

    Status: RUNNING while flying the legs; SUCCESS at the goal; FAILURE when neither a base pose nor a
    home is known (with ``goal: home``, no home), on timeout (per leg), or on a backend error.
    """

    PARAMETERS = (
        Parameter(
            "transit_climb", float, 1.0, "m", 0.0, 100.0, doc="Height of the crossing above the higher end."
        ),
        Parameter(
            "clearance",
            float,
            0.7,
            "m",
            0.0,
            100.0,
            doc="Fly straight only if the path stays this far (horizontally) from every known POI.",
        ),
        Parameter(
            "goal",
            str,
            "base",
            choices=("base", "home"),
            doc="Where to: the base pose of the structure last inspected, or home (the take-off point).",
        ),
        Parameter("along_trail", bool, False, doc="Route along the flown path (/flie/trail)."),
        *common.ROUTE,
        *common.MOTION,
    )
    READS = (keys.POSE, keys.BASE_POSE, keys.HOME, keys.INSPECTION_POIS, keys.INSPECTED_POIS, keys.TRAIL)
    WRITES = (keys.REFERENCE,)

    def __init__(
        self, name: str | None = None, remappings: Mapping[str, str] | None = None, **parameters: Any
    ):
        super().__init__(name=name, remappings=remappings, **parameters)
        self.arrival = Arrival(
            self.params.position_tolerance, self.params.yaw_tolerance, self.params.settle_time
        )

    def initialise(self) -> None:
        """Plan the legs and send the first."""
        assert self.backend is not None
        state = self.pose()
        home = self.read(keys.HOME, None)
        base = home if self.params.goal == "home" else (self.read(keys.BASE_POSE, None) or home)
        self.legs: list[ViewPose] = []
        self._leg = 0
        self._start = self.backend.time()
        if base is None:
            return
        here = np.asarray(state.position, dtype=float)
        goal = np.asarray(base.position, dtype=float)
        trail = self.read(keys.TRAIL, None)
        if self.params.along_trail and trail is not None and len(trail):
            p = self.params
            waypoints = route_along([trail], here, goal, p.link_radius, p.route_tolerance)
            self.legs = route_poses(waypoints, state.yaw, base.yaw)
            self._fly_leg()
            return
        far = float(np.linalg.norm(goal[:2] - here[:2])) > self.params.position_tolerance
        if self.params.transit_climb > 0 and far and not self._path_clear(here, goal):
            z = max(here[2], goal[2]) + self.params.transit_climb
            self.legs.append(ViewPose(np.array([here[0], here[1], z]), state.yaw))
            self.legs.append(ViewPose(np.array([goal[0], goal[1], z]), base.yaw))
        self.legs.append(ViewPose(goal, base.yaw))
        self._fly_leg()

    def _path_clear(self, here: np.ndarray, goal: np.ndarray) -> bool:
        """Does the straight path stay ``clearance`` away (horizontally) from every known POI?"""
        current = list(self.read(keys.INSPECTION_POIS, []) or [])
        finished = np.asarray(self.read(keys.INSPECTED_POIS, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        pois = np.vstack([np.asarray(current, dtype=float).reshape(-1, 3), finished])
        if len(pois) == 0:
            return False  # nothing known about what is in the way: go over
        a, b = here[:2], goal[:2]
        ab = b - a
        t = np.clip(((pois[:, :2] - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        nearest = a + t[:, None] * ab
        return bool(np.min(np.linalg.norm(pois[:, :2] - nearest, axis=1)) >= self.params.clearance)

    def _fly_leg(self) -> None:
        """Send the current leg. A waypoint on the way (not the goal) that the safety layer refuses is
        skipped: the flown path may have passed a corner closer than the clearance, and the path on to
        the next waypoint is checked (and re-routed) in turn. A refused goal fails the behaviour."""
        assert self.backend is not None
        self.arrival.reset()
        self._start = self.backend.time()
        while True:
            leg = self.legs[self._leg]
            try:
                self.send(leg.position, leg.yaw)
                return
            except ReferenceRefusedError as refusal:
                if self._leg == len(self.legs) - 1:
                    raise
                self.logger.warning(f"waypoint {self._leg + 1}/{len(self.legs)} skipped: {refusal}")
                self._leg += 1

    def update(self) -> Status:
        """Fly the legs in turn."""
        assert self.backend is not None
        if not self.legs:
            self.feedback_message = "no base pose and no home on the blackboard"
            return Status.FAILURE
        state = self.pose()
        if state.flight_state == FlightState.FAILED:
            self.feedback_message = "vehicle failed"
            return Status.FAILURE
        leg = self.legs[self._leg]
        if self.arrival.update(state, leg.position, leg.yaw):
            if self._leg == len(self.legs) - 1:
                self.feedback_message = f"at base {formatting.pose(leg.position, leg.yaw)}"
                return Status.SUCCESS
            self._leg += 1
            self._fly_leg()
            leg = self.legs[self._leg]
        elapsed = self.backend.time() - self._start
        if self.params.timeout and elapsed > self.params.timeout:
            self.feedback_message = f"leg {self._leg + 1} not reached in {elapsed:.1f} s"
            return Status.FAILURE
        dp, _ = self.arrival.errors(state, leg.position, leg.yaw)
        self.feedback_message = (
            f"leg {self._leg + 1}/{len(self.legs)} to {common.fmt_xyz(leg.position)}: {dp:.2f} m"
        )
        return Status.RUNNING


class Land(FlieBehaviour):
    """Land where the vehicle is and record the mission outcome.

    Writes: ``/flie/outcome`` (the ``outcome`` parameter) once landed.

    Status: RUNNING while descending; SUCCESS once LANDED or DISARMED; FAILURE on timeout, vehicle failure
    or a backend error.
    """

    PARAMETERS = (
        Parameter("outcome", str, "complete", doc="Written to /flie/outcome when landed."),
        common.TIMEOUT,
    )
    READS = (keys.POSE,)
    WRITES = (keys.OUTCOME,)

    def initialise(self) -> None:
        """Command the landing."""
        assert self.backend is not None
        self._start = self.backend.time()
        self.backend.land()

    def update(self) -> Status:
        """Watch the descent."""
        assert self.backend is not None
        state = self.pose()
        if state.flight_state in (FlightState.LANDED, FlightState.DISARMED):
            self.write(keys.OUTCOME, self.params.outcome)
            self.feedback_message = f"landed: {self.params.outcome}"
            return Status.SUCCESS
        if state.flight_state == FlightState.FAILED:
            self.feedback_message = "vehicle failed while landing"
            return Status.FAILURE
        elapsed = self.backend.time() - self._start
        if self.params.timeout and elapsed > self.params.timeout:
            self.feedback_message = f"not landed after {elapsed:.1f} s"
            return Status.FAILURE
        self.feedback_message = f"landing: {state.position[2]:.2f} m"
        return Status.RUNNING
