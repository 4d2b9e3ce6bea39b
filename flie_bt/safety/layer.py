"""The safety layer between the tree and the backend: a seen-space map, every reference checked before
it is flown, and a reactive guard at the control rate.

:class:`SafeBackend` is the backend as the tree sees it (the runner wraps every backend in it, as it did
with the geofence's FencedBackend), so the same rules hold on PyBullet, the scripted backend and MAVLink,
whatever the tree does:

* **Seen-space map** (:mod:`flie_bt.perception.seen_space`): every frame the mission renders or receives
  (each distinct stamp that passes through :meth:`SafeBackend.frame`), at the sensor's full range, and the
  vehicle's own body (a sphere of ``BODY_RADIUS``, marked free every control step: the flown path is free).
* **Reference check** (:func:`flie_bt.planning.routes.plan_route`): a reference whose straight path keeps
  ``clearance`` + ``tracking_margin`` from every occupied voxel is forwarded as it is (the margin is the
  vehicle's tracking and estimation error: it is the vehicle that keeps ``clearance``); a blocked one
  is re-routed (through seen-free space, or over the top of what was seen) and the layer flies the
  route's waypoints one after the other, looking along each horizontal leg and taking a frame at each
  waypoint, then the reference itself; with no route, :class:`~flie_bt.platform.ReferenceRefusedError`
  with the reason (the behaviour that sent it fails with it, or tries its next place). The path is
  checked from the vehicle's estimated position (the governor's set point is within its tracking lag of
  it, which the voxel bound's margin absorbs). Take-off (the climb) and landing (the column down to the
  ground) are checked the same way; a landing whose column is blocked flies first to the nearest spot
  (within ``LANDING_SEARCH``) whose column is clear.
* **Guard**: every control step, the motion predicted over ``guard_horizon`` (constant velocity, no
  farther than the active waypoint: the controller stops there) is checked against the map; when it comes
  within ``stop_distance`` of an occupied voxel, nearer than the vehicle is now, the layer holds the
  vehicle where it is and reports ``VehicleState.safety_block`` ("blocked by ... at ...") until the next
  reference is accepted; the behaviour that sent the last reference fails with that message, so the tree
  re-plans.
* **Every intervention** (``reroute``, ``refused``, ``stop``) is a
  :class:`~flie_bt.safety.rules.SafetyEvent`, the package's one event type: in
  :attr:`SafeBackend.interventions`, passed to ``on_intervention`` (the runner's messages, run.json), and
  marked for the telemetry's ``safety`` column (:meth:`SafeBackend.take_marks`).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from flie_bt.perception.seen_space import MapParams, SeenSpaceMap
from flie_bt.planning.routes import (
    NoRouteError,
    Route,
    RouteParams,
    clearance_of,
    plan_route,
    required_clearance,
)
from flie_bt.platform import (
    FlightState,
    Reference,
    ReferenceRefusedError,
    SensorFrame,
    VehicleState,
)
from flie_bt.safety.rules import SafetyEvent, SafetyMonitor, SafetyParams

BODY_RADIUS = 0.2  # m: the voxels this close to the vehicle's centre are free (it is there)
WAYPOINT_TOLERANCE = 0.2  # m: an intermediate waypoint is passed this close (no settling)
GUARD_PERIOD = 0.05  # s: the guard runs at least this often inside advance()
LANDING_STEP, LANDING_SEARCH = 0.25, 3.0  # m: rings searched for a clear landing column
OBSTACLE_RADIUS = 3.0  # m: a frame carries the occupied voxels within this box half-size of the camera


@dataclass
class LayerStats:
    """What the map cost, in CPU time of the calling thread (wall time on a shared machine counts the
    other processes' turns too)."""

    frames: int = 0
    insert_time_s: float = 0.0
    checks: int = 0
    check_time_s: float = 0.0


class SafeBackend:
    """A backend behind the seen-space safety rules (see the module docstring); everything the layer
    does not govern passes through unchanged (``__getattr__``)."""

    def __init__(
        self,
        backend: Any,
        params: SafetyParams | None = None,
        monitor: SafetyMonitor | None = None,
        on_intervention: Callable[[SafetyEvent], None] | None = None,
    ) -> None:
        self._backend = backend
        self.safety_params = params if params is not None else SafetyParams()
        self._monitor = monitor
        self._on_intervention = on_intervention
        self.seen_space = SeenSpaceMap(
            MapParams(
                voxel_size=self.safety_params.voxel_size,
                max_range=self.safety_params.map_range,
                max_memory_mb=self.safety_params.map_memory_mb,
                depth_noise=self.safety_params.map_depth_noise,
            )
        )
        margin = self.safety_params.tracking_margin  # the vehicle keeps clearance, not just its references
        self.route_params = RouteParams(clearance=self.safety_params.clearance + margin)
        fence = monitor.fence if monitor is not None else None
        self._fence = None if fence is None else (np.asarray(fence.lower), np.asarray(fence.upper))
        self.interventions: list[SafetyEvent] = []
        self.map_stats = LayerStats()
        self._marks: list[str] = []
        self._route: list[Reference] = []  # waypoints still to send after the active one
        self._active: Reference | None = None  # what the backend is flying to now
        self._block: tuple[float, str] | None = None
        self._land_at: np.ndarray | None = None  # a landing re-routed to a clear column: land there
        self._last_frame: SensorFrame | None = None  # the last new frame, its obstacles attached

    # ------------------------------------------------------------------ Backend protocol (governed)
    def state(self) -> VehicleState:
        """The backend's state, with the guard's block while it holds the vehicle."""
        state = self._backend.state()
        if self._block is None:
            return state
        return dataclasses.replace(state, safety_block=self._block[1], safety_block_since=self._block[0])

    def frame(self) -> SensorFrame | None:
        """The backend's frame; a new one (by stamp) is fused into the seen-space map first, and carries
        the map's occupied voxels within ``OBSTACLE_RADIUS`` of the camera (``SensorFrame.obstacles``:
        the view planner keeps its standoff from what this frame's crop misses)."""
        frame = self._backend.frame()
        if frame is None:
            return None
        last = self._last_frame
        if last is not None and frame.stamp == last.stamp:
            return last
        t0 = _time.thread_time()
        self.seen_space.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
        eye = np.asarray(frame.T_world_optical, dtype=float)[:3, 3]
        near = self.seen_space.occupied_in(eye - OBSTACLE_RADIUS, eye + OBSTACLE_RADIUS)
        self.map_stats.frames += 1
        self.map_stats.insert_time_s += _time.thread_time() - t0
        self._last_frame = dataclasses.replace(frame, obstacles=near)
        return self._last_frame

    def set_reference(self, reference: Reference) -> None:
        """Fly ``reference`` straight, or along a re-route; ReferenceRefusedError (nothing sent) when no path
        keeps the clearance or the reference is outside the geofence."""
        now = self._backend.time()
        if self._monitor is not None:
            self._monitor.check_reference(reference, now)
        state = self._backend.state()
        goal = np.asarray(reference.position, dtype=float).reshape(3)
        if state.flight_state in (FlightState.DISARMED, FlightState.LANDED, FlightState.FAILED):
            self._backend.set_reference(reference)  # the backend refuses or ignores it
            return
        self._check_height(goal)
        route = self._plan(np.asarray(state.position, dtype=float), goal)
        self._block, self._land_at = None, None
        if route.kind == "direct":
            self._route = []
            self._send(reference)
            return
        legs = self._legs(np.asarray(state.position, dtype=float), route, reference, state.yaw)
        self._intervene(
            "reroute",
            f"straight path to {_fmt(goal)} blocked by a seen obstacle at {_fmt(route.blocker)}; "
            f"{'over the top' if route.kind == 'over' else 'through seen free space'} via "
            + " ".join(_fmt(w.position) for w in legs[:-1]),
        )
        self._route = legs[1:]
        self._send(legs[0])

    def takeoff(self, altitude: float) -> None:
        """Start the climb if its column keeps the clearance (and its top is inside the geofence)."""
        state = self._backend.state()
        top = np.asarray(state.position, dtype=float) + np.array([0.0, 0.0, float(altitude)])
        if self._monitor is not None:
            self._monitor.check_reference(Reference(top, float(state.yaw)), self._backend.time())
        self._check_column(np.asarray(state.position, dtype=float), top, "the take-off climb")
        self._block = None
        self._route, self._active, self._land_at = [], None, None
        self._backend.takeoff(altitude)

    def land(self) -> None:
        """Start the landing if the column down to the ground keeps the clearance; otherwise fly to the
        nearest spot whose column does (a route the checks accept) and land there; ReferenceRefusedError when
        there is none within ``LANDING_SEARCH`` m."""
        state = self._backend.state()
        here = np.asarray(state.position, dtype=float)
        self._block = None
        self._route, self._active, self._land_at = [], None, None
        airborne = state.flight_state in (FlightState.FLYING, FlightState.TAKING_OFF)
        if airborne and not self._column_clear(here):
            spot = self._landing_spot(here)
            if spot is None:
                self._check_column(here, self._ground_below(here), "the landing")  # refuses, with the reason
            else:
                self._intervene("reroute", f"landing column at {_fmt(here)} blocked; landing at {_fmt(spot)}")
                self.set_reference(Reference(spot, float(state.yaw)))
                self._land_at = spot
                return
        self._backend.land()

    def advance(self, duration: float) -> None:
        """Let time pass; after every control period: mark the body free, progress the route, guard."""
        remaining = float(duration)
        while remaining > 1e-9:
            step = min(GUARD_PERIOD, remaining)
            self._backend.advance(step)
            remaining -= step
            self._after_step()

    def take_marks(self) -> list[str]:
        """The interventions since the last call (their kinds), for the telemetry's ``safety`` column."""
        marks, self._marks = self._marks, []
        return marks

    def map_report(self) -> dict[str, float | int]:
        """What the map cost in this run (run.json's ``safety_map``)."""
        stats, seen = self.map_stats, self.seen_space
        return {
            "frames": stats.frames,
            "insert_cpu_ms_mean": round(1000.0 * stats.insert_time_s / max(stats.frames, 1), 3),
            "checks": stats.checks,
            "check_cpu_ms_mean": round(1000.0 * stats.check_time_s / max(stats.checks, 1), 3),
            "chunks": seen.chunks,
            "memory_mb": round(seen.nbytes / 2**20, 2),
            "occupied_voxels": seen.occupied_count(),
            "evicted_chunks": seen.evicted,
        }

    def __getattr__(self, name: str) -> Any:
        return getattr(self._backend, name)

    # ------------------------------------------------------------------ internals
    def _plan(self, start: np.ndarray, goal: np.ndarray) -> Route:
        t0 = _time.thread_time()
        try:
            return plan_route(self.seen_space, start, goal, self.route_params, self._fence)
        except NoRouteError as exc:
            self._intervene("refused", str(exc))
            raise ReferenceRefusedError(f"safety: {exc}", exc.obstacle, exc.clearance) from None
        finally:
            self.map_stats.checks += 1
            self.map_stats.check_time_s += _time.thread_time() - t0

    def _check_height(self, goal: np.ndarray) -> None:
        """Refuse a reference nearer the ground than ``min_height`` (the map leaves the ground out)."""
        floor = self.safety_params.min_height  # the ground is z = 0 (the take-off point's frame)
        if goal[2] >= floor:
            return
        message = f"the reference {_fmt(goal)} is {goal[2]:.2f} m high, below min_height {floor:.2f} m"
        self._intervene("refused", message)
        raise ReferenceRefusedError(f"safety: {message}")

    def _ground_below(self, point: np.ndarray) -> np.ndarray:
        return np.array([point[0], point[1], self.seen_space.params.ground_z])

    def _column_clear(self, top: np.ndarray) -> bool:
        """The vertical column from ``top`` down to the ground keeps the clearance (or is no column)."""
        if top[2] <= self.seen_space.params.ground_z:
            return True
        clear, need, _ = self._segment_clearance(top, self._ground_below(top))
        return clear >= need

    def _segment_clearance(
        self, start: np.ndarray, end: np.ndarray
    ) -> tuple[float, float, np.ndarray | None]:
        """(clearance of the segment, the clearance it must keep from ``start``, the nearest voxel)."""
        need = required_clearance(self.seen_space, start, self.route_params.clearance)
        clear, where = clearance_of(self.seen_space, [start, end], self.route_params.clearance)
        return clear, need, where

    def _landing_spot(self, here: np.ndarray) -> np.ndarray | None:
        """The nearest point at this altitude (rings of LANDING_STEP m out to LANDING_SEARCH m) whose
        column down keeps the clearance and which a checked route reaches."""
        for radius in np.arange(LANDING_STEP, LANDING_SEARCH + 1e-9, LANDING_STEP):
            for angle in np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False):
                spot = here + radius * np.array([math.cos(angle), math.sin(angle), 0.0])
                if self._fence is not None and not (
                    np.all(spot >= self._fence[0]) and np.all(spot <= self._fence[1])
                ):
                    continue
                if not self._column_clear(spot):
                    continue
                try:
                    plan_route(self.seen_space, here, spot, self.route_params, self._fence)
                except NoRouteError:
                    continue
                return spot
        return None

    def _check_column(self, start: np.ndarray, end: np.ndarray, what: str) -> None:
        clear, need, where = self._segment_clearance(start, end)
        if clear < need:
            message = f"{what} passes {clear:.2f} m from a seen obstacle at {_fmt(where)}"
            self._intervene("refused", message)
            raise ReferenceRefusedError(f"safety: {message}")

    def _legs(self, start: np.ndarray, route: Route, reference: Reference, yaw: float) -> list[Reference]:
        """The route as references: look along each horizontal leg, the reference's yaw at the end."""
        legs, here = [], start
        for point in route.waypoints[:-1]:
            step = point - here
            if float(np.hypot(step[0], step[1])) > 0.3:
                yaw = math.atan2(step[1], step[0])
            legs.append(Reference(np.asarray(point, dtype=float), float(yaw)))
            here = point
        legs.append(Reference(np.asarray(route.waypoints[-1], dtype=float), float(reference.yaw)))
        return legs

    def _send(self, reference: Reference) -> None:
        self._backend.set_reference(reference)
        self._active = reference

    def _after_step(self) -> None:
        state = self._backend.state()
        if state.flight_state not in (FlightState.FLYING, FlightState.TAKING_OFF):
            return
        position = np.asarray(state.position, dtype=float)
        self.seen_space.mark_free(position, BODY_RADIUS)
        active = self._active
        if active is not None and self._route and _near(position, active.position, WAYPOINT_TOLERANCE):
            self._next_leg(state, position)
        elif (
            self._land_at is not None
            and not self._route
            and _near(position, self._land_at, WAYPOINT_TOLERANCE)
        ):
            self._land_at = None
            self._active = None
            self._backend.land()
            return
        if self._block is None and self.safety_params.stop_distance > 0:
            self._guard(state, position)

    def _next_leg(self, state: VehicleState, position: np.ndarray) -> None:
        """At a waypoint: look, then fly the rest of the route re-planned with what was just seen (going
        over the top, the climb shows more of what is to be crossed)."""
        self.frame()
        goal = self._route[-1]
        try:
            route = plan_route(self.seen_space, position, goal.position, self.route_params, self._fence)
        except NoRouteError as exc:
            self._hold(state, position, f"the re-route to {_fmt(goal.position)} is blocked: {exc}")
            return
        legs = self._legs(position, route, goal, state.yaw)
        self._route = legs[1:]
        self._send(legs[0])

    def _guard(self, state: VehicleState, position: np.ndarray) -> None:
        velocity = np.asarray(state.velocity, dtype=float)
        speed = float(np.linalg.norm(velocity))
        if speed < 1e-3:
            return
        horizon = self.safety_params.guard_horizon
        if self._active is not None:  # the controller stops at its target: predict no farther
            horizon = min(horizon, float(np.linalg.norm(self._active.position - position)) / speed)
        ahead = position + velocity * horizon
        stop = self.safety_params.stop_distance
        clear, where = clearance_of(self.seen_space, [position, ahead], stop)
        if clear >= stop:
            return  # the usual case: nothing seen within the stop distance ahead (one query, not two)
        here, _ = clearance_of(self.seen_space, [position], stop + 0.1)
        if clear >= here - 1e-3:
            return
        self._hold(
            state,
            position,
            f"blocked by a seen obstacle at {_fmt(where)}: the motion predicted over {horizon:.1f} s comes "
            f"{clear:.2f} m from it (stop distance {stop:.2f} m); holding at {_fmt(position)}",
        )

    def _hold(self, state: VehicleState, position: np.ndarray, message: str) -> None:
        """Stop and hold where the vehicle is; report the block until the next accepted reference."""
        self._backend.set_reference(Reference(position.copy(), float(state.yaw)))
        self._route, self._active, self._land_at = [], None, None
        self._block = (self._backend.time(), message)
        self._intervene("stop", message)

    def _intervene(self, kind: str, message: str) -> None:
        event = SafetyEvent(self._backend.time(), kind, message)
        self.interventions.append(event)
        self._marks.append(kind)
        if self._on_intervention is not None:
            self._on_intervention(event)


def _fmt(p: np.ndarray | None) -> str:
    if p is None:
        return "-"
    return "(" + ", ".join(f"{float(v):.2f}" for v in np.asarray(p).reshape(3)) + ")"


def _near(a: np.ndarray, b: np.ndarray, tolerance: float) -> bool:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b))) <= tolerance
