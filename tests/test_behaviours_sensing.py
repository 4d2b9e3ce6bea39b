"""GatherPose and GatherFrame: the backend's state on the blackboard; frames only on request."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours import GatherFrame, GatherPose
from flie_bt.platform import FlightState, Reference
from flie_bt.safety import SafetyParams
from flie_bt.testing import Harness, box, scripted_backend

WALL = box((2.0, 0.0, 1.0), (0.2, 4.0, 2.0))  # face at x = 1.9


def backend(**kw):
    return scripted_backend([WALL], start=(1.0, 0.0, 1.0), flying=True, resolution=(64, 40), **kw)


def test_gather_pose_publishes_the_state_every_tick():
    b = backend()
    g = GatherPose()
    harness = Harness(g, b, gather=False)
    assert harness.tick() == Status.SUCCESS
    pose = harness.get("pose")
    np.testing.assert_allclose(pose.position, [1.0, 0.0, 1.0])
    assert pose.stamp == 0.0 and "flying" in g.feedback_message
    harness.tick()
    assert harness.get("pose").stamp == pytest.approx(0.05)


def test_gather_pose_fails_when_the_vehicle_has_crashed():
    b = backend()
    b.set_reference(Reference(np.array([2.0, 0.0, 1.0]), 0.0))  # into the wall
    b.advance(2.0)
    assert b.state().flight_state == FlightState.FAILED
    harness = Harness(GatherPose(), b, gather=False)
    assert harness.tick() == Status.FAILURE
    assert harness.get("outcome") == "vehicle failed"
    harness = Harness(GatherPose(fail_on_vehicle_failure=False), b, gather=False)
    assert harness.tick() == Status.SUCCESS


def test_gather_frame_is_idle_until_requested():
    b = backend()
    g = GatherFrame()
    harness = Harness(g, b)
    harness.tick(3)
    assert b.frames_rendered == 0 and harness.get("frame/seq") == 0
    assert harness.get("cloud").shape == (0, 3) and harness.get("frame/raw") is None
    assert g.feedback_message == "idle (no frame requested)"


def test_a_request_yields_one_filtered_frame():
    b = backend()
    harness = Harness(GatherFrame(), b, gather=False)
    harness.set("frame/request", True)
    assert harness.tick() == Status.SUCCESS
    assert b.frames_rendered == 1 and harness.get("frame/seq") == 1
    assert harness.get("frame/request") is False
    cloud = harness.get("cloud")
    assert len(cloud) > 0
    np.testing.assert_allclose(cloud[:, 0], 1.9, atol=0.03)  # the wall face, 0.9 m ahead
    assert (np.abs(cloud[:, 1]) <= 0.9 * np.tan(np.radians(43)) + 0.05).all()
    assert harness.get("frame/raw").rgb.shape == (40, 64, 3)
    assert harness.get("frame/pose").stamp == harness.get("frame/stamp") == 0.0
    harness.tick(2)
    assert b.frames_rendered == 1  # the request was consumed


def test_filter_parameters_apply():
    b = backend()
    harness = Harness(GatherFrame(max_range=0.8), b, gather=False)
    harness.set("frame/request", True)
    harness.tick()
    assert len(harness.get("cloud")) == 0  # the wall is 0.9 m away
    assert harness.get("frame/raw").depth.max() == pytest.approx(0.9, abs=1e-3)


def test_no_frame_keeps_the_request_pending():
    b = backend()
    b.faults.no_frames = True
    g = GatherFrame()
    harness = Harness(g, b, gather=False)
    harness.set("frame/request", True)
    assert harness.tick() == Status.SUCCESS and "pending" in g.feedback_message
    assert harness.get("frame/request") is True and harness.get("frame/seq") == 0
    b.faults.no_frames = False
    harness.tick()
    assert harness.get("frame/seq") == 1


def test_always_captures_every_tick_and_errors_fail():
    b = backend()
    harness = Harness(GatherFrame(always=True), b, gather=False)
    harness.tick(3)
    assert harness.get("frame/seq") == 3
    b.faults.raise_on.add("frame")
    assert harness.tick() == Status.FAILURE
    assert "BackendError" in harness.behaviour.feedback_message


# -- bad frames (issue 7): never published; past frame_timeout, hold and land ---------------------------


def _serve(b, make):
    """Make ``b.frame()`` return ``make(real_frame)``."""
    real = b.frame
    b.frame = lambda: make(real())  # type: ignore[method-assign]


def test_empty_and_nan_frames_are_dropped_and_the_request_stays_pending():
    b = backend()
    harness = Harness(GatherFrame(), b, gather=False)
    harness.set("frame/request", True)
    b.faults.blank_frames = 1
    assert harness.tick() == Status.SUCCESS
    assert "invalid frame (empty depth)" in harness.feedback and "pending" in harness.feedback
    assert harness.get("frame/seq") == 0 and harness.get("frame/request") is True
    _serve(b, lambda f: dataclasses.replace(f, depth=np.full_like(f.depth, np.nan)))
    harness.tick()
    assert "invalid frame (NaN depth)" in harness.feedback and harness.get("frame/seq") == 0


def test_a_stale_frame_is_dropped_and_the_next_new_one_published():
    b = backend()
    harness = Harness(GatherFrame(), b, gather=False)
    harness.set("frame/request", True)
    harness.tick()
    assert harness.get("frame/seq") == 1
    first = harness.get("frame/raw")
    _serve(b, lambda f: first)  # a stalled camera: its last frame again, same stamp
    harness.set("frame/request", True)
    harness.tick(3)
    assert "stale frame" in harness.feedback and harness.get("frame/seq") == 1
    b.frame = type(b).frame.__get__(b)  # the camera recovers
    harness.tick()
    assert harness.get("frame/seq") == 2 and harness.get("frame/stamp") > first.stamp


def test_reject_invalid_off_publishes_blank_frames():
    b = backend()
    b.faults.blank_frames = 1
    harness = Harness(GatherFrame(reject_invalid=False), b, gather=False)
    harness.set("frame/request", True)
    harness.tick()
    assert harness.get("frame/seq") == 1 and len(harness.get("cloud")) == 0


def test_no_valid_frame_within_the_timeout_holds_for_the_hold_time_lands_and_fails():
    b = backend()
    b.faults.no_frames = True
    harness = Harness(GatherFrame(frame_timeout=1.0), b, gather=False, safety=SafetyParams(hold_time=0.5))
    harness.set("frame/request", True)
    assert harness.tick(20) == Status.SUCCESS  # 0.95 s: still waiting
    assert harness.tick() == Status.RUNNING
    failed_at = b.time()
    assert harness.feedback.startswith("camera failed: no valid frame for 1.0 s (last: no frame available)")
    assert harness.feedback.endswith("holding, then landing")
    assert harness.get("outcome").startswith("camera failed")
    np.testing.assert_allclose(harness.get("reference").position, [1.0, 0.0, 1.0])  # held where it was
    while b.state().flight_state == FlightState.FLYING:  # the hold: safety.hold_time
        assert harness.tick() == Status.RUNNING
    assert b.state().flight_state == FlightState.LANDING
    assert b.time() - failed_at == pytest.approx(0.5)  # landing commanded on the tick 0.5 s after it
    assert harness.tick_until(Status.FAILURE, max_ticks=400) == Status.FAILURE
    assert b.state().flight_state == FlightState.LANDED and harness.feedback.endswith("landed")


def test_without_a_hold_time_a_camera_failure_lands_at_once():
    b = backend()
    b.faults.no_frames = True
    harness = Harness(GatherFrame(frame_timeout=1.0), b, gather=False, safety=SafetyParams(hold_time=0.0))
    harness.set("frame/request", True)
    assert harness.tick(21) == Status.RUNNING
    assert b.state().flight_state == FlightState.LANDING and harness.feedback.endswith("; landing")


def test_frame_timeout_zero_waits_forever():
    b = backend()
    b.faults.no_frames = True
    harness = Harness(GatherFrame(frame_timeout=0.0), b, gather=False)
    harness.set("frame/request", True)
    assert harness.tick(400) == Status.SUCCESS and "request pending (20.0 s)" in harness.feedback
    assert b.state().flight_state == FlightState.FLYING
