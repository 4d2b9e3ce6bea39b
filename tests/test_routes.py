"""Routes through seen space: a segment through a seen wall is re-routed, never flown straight."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from flie_bt.backends.scripted import World
from flie_bt.perception.seen_space import SeenSpaceMap
from flie_bt.planning.routes import NoRouteError, RouteParams, clearance_of, plan_route
from flie_bt.testing import box, scripted_backend


def seen_from(boxes, start=(0.0, 0.0, 1.0), yaws=(0.0,)) -> tuple[SeenSpaceMap, World]:
    """The map of frames taken at ``start`` looking along each of ``yaws``."""
    seen = SeenSpaceMap()
    world = None
    for yaw in yaws:
        backend = scripted_backend(
            boxes, start=start, start_yaw=yaw, flying=True, resolution=(848, 480), max_depth=6.0
        )
        frame = backend.frame()
        seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
        world = backend.world
    return seen, world


def path_clearance(world: World, path: list[np.ndarray]) -> float:
    """The true clearance of a polyline to the world's boxes, sampled every 2 cm."""
    worst = np.inf
    for a, b in itertools.pairwise(path):
        n = max(2, int(np.linalg.norm(b - a) / 0.02) + 1)
        for t in np.linspace(0.0, 1.0, n):
            worst = min(worst, world.clearance(a + (b - a) * t))
    return worst


WALL = box(center=(2.1, 0.0, 1.0), size=(0.2, 3.0, 2.0))  # x 2.0..2.2, y -1.5..1.5, up to 2 m


def test_a_clear_straight_path_is_flown_straight() -> None:
    seen, _ = seen_from([WALL])
    route = plan_route(seen, np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 1.2]))
    assert route.kind == "direct" and len(route.waypoints) == 1


def test_a_segment_through_a_seen_wall_is_re_routed_keeping_the_clearance() -> None:
    seen, world = seen_from([WALL])
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([3.5, 0.0, 1.0])
    straight, _ = clearance_of(seen, [start, goal], 0.5)
    assert straight == 0.0
    route = plan_route(seen, start, goal, RouteParams(clearance=0.5))
    assert route.kind in ("free", "over") and route.blocker is not None
    path = [start, *route.waypoints]
    assert np.allclose(path[-1], goal)
    assert path_clearance(world, path) >= 0.5 - 1e-6  # measured against the true wall, not the map


def test_the_route_goes_through_an_opening_the_camera_saw_through() -> None:
    # Two wall halves with a 1.6 m gap at y 1.2..2.8 and a back wall behind: seen from the start looking
    # +x and towards the gap, the rays through the gap return from the back wall, so the gap is known free.
    left = box(center=(2.1, -0.3, 1.0), size=(0.2, 3.0, 2.0))  # y -1.8..1.2
    right = box(center=(2.1, 4.3, 1.0), size=(0.2, 3.0, 2.0))  # y 2.8..5.8
    back = box(center=(5.1, 2.0, 1.0), size=(0.2, 8.0, 2.0))
    seen, world = seen_from([left, right, back], yaws=(0.0, 0.6))
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([3.0, 1.0, 1.0])  # behind the left half
    fence = (np.array([-5.0, -5.0, 0.0]), np.array([8.0, 8.0, 2.2]))  # no room to go over the 2 m walls
    route = plan_route(seen, start, goal, RouteParams(), fence)
    path = [start, *route.waypoints]
    assert route.kind == "free"
    assert max(p[1] for p in path) > 1.5  # through the gap
    assert path_clearance(world, path) >= 0.5 - 1e-6


def test_a_goal_too_near_a_seen_obstacle_has_no_route_and_says_where() -> None:
    seen, _ = seen_from([WALL])
    with pytest.raises(NoRouteError, match=r"from a seen obstacle at \(2\.05"):
        plan_route(seen, np.array([0.0, 0.0, 1.0]), np.array([1.8, 0.0, 1.0]))


def test_no_route_when_neither_free_space_nor_the_fence_leave_a_way() -> None:
    seen, _ = seen_from([WALL])
    fence = (np.array([-5.0, -5.0, 0.0]), np.array([8.0, 8.0, 2.2]))  # the top is 2.1 + 0.5 + 0.5 away
    with pytest.raises(NoRouteError, match="no route keeps"):
        plan_route(seen, np.array([0.0, 0.0, 1.0]), np.array([3.5, 0.0, 1.0]), RouteParams(), fence)


def test_a_vehicle_already_too_near_may_leave_but_not_come_nearer() -> None:
    seen, _ = seen_from([WALL])
    near = np.array([1.6, 0.0, 1.0])  # 0.4 m from the wall's face, inside the 0.5 m clearance
    assert plan_route(seen, near, np.array([0.5, 0.0, 1.0])).kind == "direct"  # backing off
    with pytest.raises(NoRouteError):
        plan_route(seen, near, np.array([1.75, 0.0, 1.0]))  # nearer still


def test_from_inside_the_clearance_no_reference_ends_nearer_than_the_start() -> None:
    """The path may dip a little below the start (its voxel staircase); the reference may not, or a
    loop stepping along a wall could creep in 0.05 m a step."""
    seen, _ = seen_from([WALL])
    start = np.array([1.55, 0.0, 1.0])
    here, _ = clearance_of(seen, [start], 1.0)
    assert 0.4 < here < 0.5
    with pytest.raises(NoRouteError, match="from a seen obstacle") as refused:
        plan_route(seen, start, start + np.array([0.03, 0.3, 0.0]))  # 0.03 m nearer
    assert refused.value.clearance == pytest.approx(here)
    assert plan_route(seen, start, start + np.array([-0.01, 0.3, 0.0])).kind == "direct"  # along, no nearer
