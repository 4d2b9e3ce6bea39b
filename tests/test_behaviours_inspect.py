"""Inspect: one view-planning step per reached pose, climbing on revisits, ending at the top."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt.behaviours import Inspect, SceneRecog
from flie_bt.planning.inspection import InspectionParams, ViewPose, next_view_pose
from flie_bt.testing import Harness, box, scripted_backend

BOX = box((2.0, 0.0, 0.8), (1.0, 1.0, 1.6))  # face at x = 1.5
TALL_WALL = box((2.0, 0.0, 2.0), (0.2, 6.0, 4.0))  # face at x = 1.9


def facing(structure, x=0.5, resolution=(160, 100), **kw):
    return scripted_backend([structure], start=(x, 0.0, 1.0), flying=True, resolution=resolution, **kw)


def test_first_step_plans_from_the_capture_pose():
    b = facing(BOX)
    inspect = Inspect()
    harness = Harness(inspect, b)
    assert harness.tick() == Status.RUNNING and inspect.feedback_message == "waiting for a frame"
    assert harness.tick() == Status.RUNNING
    assert inspect.feedback_message.startswith("step 1, level 0")
    poi = harness.get("poi")
    assert poi[0] == pytest.approx(1.5, abs=0.03) and abs(poi[1]) < 0.05
    expected = next_view_pose(np.array([0.5, 0.0, 1.0]), poi, InspectionParams())
    np.testing.assert_allclose(b.references[-1].position, expected.position)
    assert b.references[-1].yaw == pytest.approx(expected.yaw)
    poses = harness.get("inspection/poses")
    assert len(poses) == 2 and poses[0] == harness.get("base_pose")
    np.testing.assert_allclose(poses[0].position, [0.5, 0.0, 1.0])
    assert harness.get("engaged") is True and harness.get("inspection/level") == 0
    assert harness.get("scene/new_loop") is True  # a new structure: SceneRecog takes a new I_q


def test_waits_at_each_reached_pose_for_a_fresh_frame():
    b = facing(BOX)
    harness = Harness(Inspect(settle_time=0.2), b)
    harness.tick_until(lambda h: b.frames_rendered == 3, max_ticks=400)
    # each frame is planned on in the tick it arrives; it was captured at the pose planned before
    refs = b.references
    assert len(refs) == 3
    np.testing.assert_allclose(harness.get("frame/pose").position, refs[-2].position, atol=0.1)


def test_a_full_inspection_climbs_on_revisits_and_ends_at_the_top():
    b = facing(BOX, resolution=(320, 200))
    inspect = Inspect()
    tree = py_trees.composites.Sequence("Inspecting", memory=False, children=[SceneRecog(), inspect])
    harness = Harness(tree, b)
    harness.tick_until(Status.SUCCESS, max_ticks=6000)
    assert "inspection finished: 2 level(s)" in inspect.feedback_message
    assert harness.get("engaged") is False and harness.get("inspected/count") == 1
    assert harness.get("inspection/level") == 1
    base = harness.get("inspection/poses")
    assert 20 <= len(base) <= 40  # one loop of ~0.37 m steps around a 1 m box at 1 m
    assert all(abs(p.position[2] - 1.0) < 0.1 for p in base)  # only the base loop
    pois = harness.get("inspected/pois")
    assert pois.shape[1] == 3 and pois[:, 2].max() > 1.4
    for p in pois:  # every POI is on the box surface
        assert abs(BOX.distance(p)) < 0.05
    assert b.min_clearance > 0.6


def test_visited_scene_climbs_one_level_and_is_consumed():
    b = facing(TALL_WALL, x=0.9)
    harness = Harness(Inspect(), b, blackboard={"visited_scene": True})
    harness.tick(2)
    ref = b.references[-1]
    assert ref.position[2] == pytest.approx(1.0 + math.tan(math.radians(28.5)), abs=0.02)
    assert harness.get("inspection/level") == 1 and harness.get("visited_scene") is False
    assert len(harness.get("inspection/poses")) == 1  # climbed: nothing appended to the base loop


def test_top_edge_guard_against_the_paper_end_test():
    # square-on to a tall wall, the next level is exactly the top of the view: the paper's test alone
    # would end the inspection here
    b = facing(TALL_WALL, x=0.9)
    paper = Harness(Inspect(top_margin_deg=0.0), b, blackboard={"visited_scene": True})
    assert paper.tick(2) == Status.SUCCESS
    guarded = Harness(Inspect(), facing(TALL_WALL, x=0.9), blackboard={"visited_scene": True})
    assert guarded.tick(2) == Status.RUNNING


def test_max_loop_steps_forces_a_climb_and_max_levels_ends():
    b = facing(TALL_WALL, x=0.9)
    harness = Harness(Inspect(max_loop_steps=2, max_levels=2), b)
    harness.tick_until(Status.SUCCESS, max_ticks=2000)
    assert "2 level(s)" in harness.feedback
    assert harness.get("inspection/level") == 1


def test_empty_cloud_means_structure_lost_and_engaged_stays():
    b = facing(BOX, x=-1.0)  # the face 2.5 m away: beyond max_range, only the (masked) ground is seen
    harness = Harness(
        Inspect(), b, blackboard={"engaged": True, "inspection/poses": [], "inspection/level": 0}
    )
    assert harness.run() == Status.FAILURE
    assert harness.feedback == "structure lost: P_c is empty"
    assert harness.get("engaged") is True


def test_re_engaging_continues_the_same_inspection():
    start = ViewPose(np.array([0.5, 0.0, 1.0]), 0.0)
    state = {
        "engaged": True,
        "inspection/poses": [start, start],
        "inspection/level": 1,
        "inspection/pois": [np.array([1.5, 0.0, 1.0])],
        "base_pose": start,
    }
    harness = Harness(Inspect(), facing(BOX, x=0.5), blackboard=state)
    harness.tick(2)
    assert harness.get("inspection/level") == 1
    assert len(harness.get("inspection/poses")) == 2  # level 1: nothing appended
    assert len(harness.get("inspection/pois")) == 2
    assert harness.get("base_pose") is start


def test_finished_structures_are_ignored():
    pois = np.array([[1.5, y, 1.0] for y in np.linspace(-0.5, 0.5, 5)] + [[2.5, 0.0, 1.0]])
    harness = Harness(Inspect(), facing(BOX), blackboard={"inspected/pois": pois})
    assert harness.run() == Status.FAILURE
    assert harness.feedback == "structure lost: P_c is empty"  # the finished structure's points are dropped
    unfinished = Harness(Inspect(), facing(BOX))
    assert unfinished.tick(2) != Status.FAILURE, unfinished.feedback  # the same view, nothing finished


def test_unreachable_view_pose_times_out():
    b = facing(BOX, max_speed=0.01)
    harness = Harness(Inspect(timeout=0.5), b)
    harness.tick_until(Status.FAILURE, max_ticks=100)
    assert "not reached" in harness.feedback


def test_blank_frames_never_become_a_view_pose_inspect_holds_and_re_requests():
    b = facing(BOX, x=0.5)
    b.faults.blank_frames = 5  # the first five frames are empty (all-zero depth)
    inspect = Inspect()
    harness = Harness(inspect, b)
    harness.tick(6)  # the first tick requests; the next five get blank frames
    assert harness.status == Status.RUNNING and inspect.feedback_message == "waiting for a frame"
    assert harness.get("frame/seq") == 0 and harness.get("reference", None) is None  # nothing sent: holds
    assert b.frames_rendered == 5  # asked again every tick
    harness.tick()
    assert harness.get("frame/seq") == 1
    np.testing.assert_allclose(harness.get("poi")[0], 1.5, atol=0.02)  # planned on the first valid frame
    assert harness.get("reference") is not None


def test_the_standoff_is_held_from_finished_structures_too():
    """A finished structure's points are not inspected again, but the next pose keeps d_safety from them.

    A thin wall 0.8 m ahead (finished: its POIs are excluded) hides most of a new wall 1.4 m ahead; the
    POI is on the new wall's visible part, to the right. The planner's step (left, and 0.4 m forward)
    would put the vehicle ~0.4 m from the finished wall; hold_standoff pushes it back to d_safety.
    """
    finished = box((1.05, 0.65, 1.0), (0.1, 1.7, 2.0))  # face x = 1.0, y -0.2 .. 1.5
    new = box((1.7, 0.0, 1.0), (0.2, 4.0, 2.0))  # face x = 1.6
    pois = np.array([[1.0, y, 1.0] for y in np.linspace(-0.2, 1.5, 8)])
    start = np.array([0.2, 0.0, 1.0])
    backend = scripted_backend([finished, new], start=tuple(start), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(hold_standoff=True), backend, blackboard={"inspected/pois": pois})
    assert harness.tick() == Status.RUNNING  # waiting for the frame
    assert harness.tick() == Status.RUNNING, harness.feedback
    poi = harness.get("poi")
    assert poi[0] == pytest.approx(1.6, abs=0.03) and poi[1] < -0.2  # the new wall, beside the finished one
    planned = next_view_pose(start, poi, InspectionParams())
    assert 1.0 - planned.position[0] < 0.5 and -0.2 < planned.position[1] < 1.5  # before the finished wall
    sent = backend.references[-1].position
    assert 1.0 - sent[0] == pytest.approx(1.0, abs=0.05)  # d_safety from the finished wall's face
