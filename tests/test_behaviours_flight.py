"""TakeOff, GoTo, ReturnToBase and Land against the scripted vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours import GoTo, Land, ReturnToBase, TakeOff
from flie_bt.behaviours.parameters import ParameterError
from flie_bt.planning.inspection import ViewPose
from flie_bt.platform import FlightState, ReferenceRefusedError
from flie_bt.testing import Harness, box, scripted_backend


def ground(**kw):
    return scripted_backend(start=(1.0, 2.0, 0.0), resolution=(16, 10), **kw)


def air(**kw):
    return scripted_backend(start=(0.0, 0.0, 1.0), flying=True, resolution=(16, 10), **kw)


def test_takeoff_arms_climbs_and_records_home():
    b = ground()
    t = TakeOff(altitude=1.5)
    harness = Harness(t, b)
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    assert b.state().flight_state == FlightState.FLYING
    assert b.true_position[2] == pytest.approx(1.5, abs=0.1)
    home = harness.get("home")
    np.testing.assert_allclose(home.position, [1.0, 2.0, 1.5])
    assert harness.get("outcome") == ""
    assert Status.RUNNING in harness.statuses() and "flying at" in t.feedback_message


def test_takeoff_when_already_flying_succeeds_at_once():
    harness = Harness(TakeOff(altitude=1.0, settle_time=0.0), air())
    assert harness.tick() == Status.SUCCESS
    settling = Harness(TakeOff(altitude=1.0), air())
    assert settling.tick_until(Status.SUCCESS, max_ticks=20) == Status.SUCCESS
    assert settling.statuses()[:6] == [Status.RUNNING] * 6  # 0.3 s of settling at 20 Hz


def test_takeoff_refused_or_too_slow_fails():
    b = ground()
    b.faults.raise_on.add("arm")
    t = TakeOff()
    harness = Harness(t, b)
    assert harness.tick() == Status.FAILURE
    assert "BackendError" in t.feedback_message
    slow = Harness(TakeOff(altitude=5.0, timeout=1.0), ground(climb_speed=0.1))
    slow.tick_until(Status.FAILURE, max_ticks=100)
    assert "not reached" in slow.feedback


def test_goto_literal_pose_reaches_and_keeps_yaw_when_not_given():
    b = air(start_yaw=0.5)
    g = GoTo(position=(1.0, -1.0, 1.5))
    harness = Harness(g, b)
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    np.testing.assert_allclose(b.true_position, [1.0, -1.0, 1.5], atol=0.1)
    assert b.state().yaw == pytest.approx(0.5)
    assert harness.get("reference").position.tolist() == [1.0, -1.0, 1.5]
    assert "reached" in g.feedback_message


def test_goto_from_a_blackboard_key_with_a_view_pose_or_a_vector():
    for value, yaw in ((ViewPose(np.array([0.5, 0.5, 1.0]), 1.0), 1.0), ([0.5, 0.5, 1.0, -1.0], -1.0)):
        b = air()
        harness = Harness(GoTo(key="/flie/explore/target"), b, blackboard={"explore/target": value})
        harness.tick_until(Status.SUCCESS, max_ticks=200)
        assert b.state().yaw == pytest.approx(yaw, abs=0.1)


def test_goto_key_remapping_and_missing_target():
    b = air()
    harness = Harness(
        GoTo(key="target", remappings={"target": "/mission/waypoint"}),
        b,
        blackboard={"/mission/waypoint": [0.0, 1.0, 1.0]},
    )
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    empty = Harness(GoTo(key="/flie/explore/target"), air(), blackboard={"explore/target": None})
    assert empty.tick() == Status.FAILURE and "no target pose" in empty.feedback


def test_goto_needs_exactly_one_of_position_and_key():
    with pytest.raises(ParameterError):
        GoTo()
    with pytest.raises(ParameterError):
        GoTo(position=(0, 0, 1), key="/flie/explore/target")


def test_goto_times_out():
    harness = Harness(GoTo(position=(50.0, 0.0, 1.0), timeout=1.0), air())
    harness.tick_until(Status.FAILURE, max_ticks=100)
    assert "not reached in" in harness.feedback


def test_goto_fails_when_the_backend_refuses():
    b = air()
    b.faults.raise_on.add("set_reference")
    harness = Harness(GoTo(position=(1.0, 0.0, 1.0)), b)
    assert harness.tick() == Status.FAILURE and "BackendError" in harness.feedback


def test_return_to_base_climbs_over_then_descends_onto_the_base_pose():
    # finished on the far side of a 1.6 m box at the top level; base on the near side
    structure = box((2.0, 0.0, 0.8), (1.0, 1.0, 1.6))
    b = scripted_backend(
        [structure], start=(3.5, 0.0, 1.55), start_yaw=math.pi, flying=True, resolution=(16, 10)
    )
    base = ViewPose(np.array([0.5, 0.0, 1.0]), 0.0)
    r = ReturnToBase()
    pois = [np.array([1.5, y, 1.0]) for y in (-0.4, 0.0, 0.4)] + [np.array([2.5, 0.0, 1.5])]
    harness = Harness(r, b, blackboard={"base_pose": base, "inspection/pois": pois})
    peak = 0.0

    def watch(h):
        nonlocal peak
        peak = max(peak, float(b.true_position[2]))
        return h.status == Status.SUCCESS

    harness.tick_until(watch, max_ticks=1000)
    np.testing.assert_allclose(b.true_position, [0.5, 0.0, 1.0], atol=0.1)
    assert peak == pytest.approx(2.55, abs=0.05)  # 1 m above the higher end
    assert b.min_clearance > 0.9  # never cut through the box
    assert "at base" in r.feedback_message


def test_return_to_base_flies_straight_when_the_path_is_clear():
    b = air()
    pois = np.array([[3.0, 3.0, 1.0]])  # far from the path
    base = ViewPose(np.array([1.0, 0.0, 1.0]), 0.0)
    harness = Harness(ReturnToBase(), b, blackboard={"base_pose": base, "inspected/pois": pois})
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    assert len(b.references) == 1
    blocked = air()
    pois = np.array([[0.5, 0.3, 1.0]])  # 0.3 m beside the path
    harness = Harness(ReturnToBase(), blocked, blackboard={"base_pose": base, "inspected/pois": pois})
    harness.tick_until(Status.SUCCESS, max_ticks=400)
    assert len(blocked.references) == 3


def test_return_to_base_falls_back_to_home_and_straight_line():
    b = air()
    harness = Harness(
        ReturnToBase(transit_climb=0.0), b, blackboard={"home": ViewPose(np.array([1.0, 0.0, 1.0]), 0.0)}
    )
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    assert len(b.references) == 1
    nothing = Harness(ReturnToBase(), air())
    assert nothing.tick() == Status.FAILURE and "no base pose" in nothing.feedback


def test_land_descends_and_records_the_outcome():
    b = air()
    land = Land(outcome="done")
    harness = Harness(land, b)
    harness.tick_until(Status.SUCCESS, max_ticks=200)
    assert b.state().flight_state == FlightState.LANDED
    assert harness.get("outcome") == "done" and "landed" in land.feedback_message


def test_return_along_the_trail_skips_a_waypoint_the_safety_layer_refuses():
    # the flown path passed a corner at (1, 0.4): its waypoint is refused as too near it, the next is not
    b = air()
    corner = np.array([1.0, 0.4, 1.0])
    send = b.set_reference

    def refuse_near_corner(reference):
        if float(np.linalg.norm(reference.position - corner)) < 0.5:
            raise ReferenceRefusedError("too near a seen obstacle", obstacle=corner, clearance=0.5)
        send(reference)

    b.set_reference = refuse_near_corner
    trail = np.array([[2.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    home = ViewPose(np.array([2.0, 0.0, 1.0]), 0.0)
    r = ReturnToBase(goal="home", along_trail=True)
    harness = Harness(r, b, blackboard={"home": home, "trail": trail})
    harness.tick_until(Status.SUCCESS, max_ticks=400)
    np.testing.assert_allclose(b.true_position, home.position, atol=0.1)
    assert all(float(np.linalg.norm(ref.position - corner)) >= 0.5 for ref in b.references)
    refused_goal = Harness(
        ReturnToBase(goal="home", transit_climb=0.0), b, blackboard={"home": ViewPose(corner, 0.0)}
    )
    assert refused_goal.tick() == Status.FAILURE and "too near" in refused_goal.feedback
