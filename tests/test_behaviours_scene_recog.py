"""SceneRecog: the query image at the start of each loop, a revisit after leaving, a new loop after."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours import SceneRecog
from flie_bt.perception.camera import CameraIntrinsics
from flie_bt.platform import DeferredImage, SensorFrame
from flie_bt.testing import Harness, box, scripted_backend

BOX = box((2.0, 0.0, 0.8), (1.0, 1.0, 1.6))


def view(x: float, y: float, yaw: float):
    """The RGB image from a pose around BOX."""
    return scripted_backend([BOX], start=(x, y, 1.0), start_yaw=yaw, flying=True).frame().rgb


START = view(0.5, 0.0, 0.0)
NEAR = view(0.5, 0.37, 0.0)
AWAY = [view(2.0, 1.5, -math.pi / 2), view(3.5, 0.0, math.pi), view(2.0, -1.5, math.pi / 2)]
BACK = view(0.5, -0.05, 0.0)


class Feed:
    """Publishes images as if GatherFrame had captured them; with ``deferred``, as a simulated camera
    does (the image made on the frame's first read of ``rgb``; ``renders`` counts those reads)."""

    def __init__(self, harness: Harness, deferred: bool = False) -> None:
        self.harness = harness
        self.seq = 0
        self.deferred = deferred
        self.renders = 0

    def __call__(self, image) -> Status:
        self.seq += 1
        colour = image
        if self.deferred and image is not None:
            colour = DeferredImage(lambda: self._render(image))
        k = CameraIntrinsics(1, 1, 1.0, 1.0, 0.5, 0.5)
        frame = SensorFrame(np.ones((1, 1), np.float32), colour, k, np.eye(4), 0.05 * self.seq)
        self.harness.set("frame/seq", self.seq)
        self.harness.set("frame/raw", frame)
        return self.harness.tick()

    def _render(self, image):
        self.renders += 1
        return image


def pose(x: float, y: float, yaw: float):
    from flie_bt.platform import VehicleState

    return VehicleState(np.array([x, y, 1.0]), yaw, 0.0)


# The capture poses of START, NEAR, AWAY and BACK: once round BOX, facing it.
START_POSE, NEAR_POSE, BACK_POSE = pose(0.5, 0.0, 0.0), pose(0.5, 0.37, 0.0), pose(0.5, -0.05, 0.0)
AWAY_POSES = [pose(2.0, 1.5, -math.pi / 2), pose(3.5, 0.0, math.pi), pose(2.0, -1.5, math.pi / 2)]
HALF_WAY = list(zip([START, NEAR, *AWAY[:2]], [START_POSE, NEAR_POSE, *AWAY_POSES[:2]], strict=True))


def test_a_loop_query_departure_revisit_and_next_loop():
    scene = SceneRecog(horizon=3, score_frames="all")  # the paper's: every frame scored
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    assert feed_posed(feed, START, START_POSE) == Status.SUCCESS
    assert "new query image" in scene.feedback_message
    assert harness.get("visited_scene") is False
    feed_posed(feed, NEAR, NEAR_POSE)
    assert harness.get("visited_scene") is False  # just after I_q: cannot fire
    for image, where in zip(AWAY, AWAY_POSES, strict=True):
        feed_posed(feed, image, where)
        assert harness.get("visited_scene") is False
    result = harness.get("scene/result")
    assert result.departed and result.similarity < result.threshold
    feed_posed(feed, BACK, BACK_POSE)  # round the box (360°) and back at the start
    assert harness.get("visited_scene") is True and "REVISIT (turned 360°" in scene.feedback_message
    assert harness.get("scene/result").revisit
    feed_posed(feed, NEAR, NEAR_POSE)  # the next frame starts the next loop
    assert "new query image" in scene.feedback_message and harness.get("visited_scene") is False
    assert harness.get("scene/seq") == feed.seq


def test_a_revisit_from_orb_alone_is_refused():
    """The start's image seen half-way round (as on plain blocks, whose scores are noise): no revisit.
    (With every frame scored: ``gated`` does not even score it, test_gated_scoring_...)"""
    scene = SceneRecog(horizon=3, score_frames="all")
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    for image, where in HALF_WAY:
        feed_posed(feed, image, where)
    feed_posed(feed, BACK, AWAY_POSES[1])  # ORB fires on the far side: turned 180°, 3 m from I_q
    assert harness.get("visited_scene") is False
    assert "ORB revisit refused: turned 180°, 3.00 m from I_q" in scene.feedback_message
    assert harness.get("scene/result").revisit is False  # telemetry's revisit column says what counted
    feed_posed(feed, AWAY[2], AWAY_POSES[2])
    feed_posed(feed, BACK, BACK_POSE)  # gone round: now it counts
    assert harness.get("visited_scene") is True


def test_without_capture_poses_no_revisit_counts():
    scene = SceneRecog(horizon=3, score_frames="all")
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    for image in [START, NEAR, *AWAY, BACK]:
        feed(image)
    assert harness.get("visited_scene") is False and "no capture pose: no revisit" in scene.feedback_message
    gated = SceneRecog(horizon=3)  # nothing can count: once the guard is open, nothing is scored
    harness = Harness(gated, gather=False)
    feed = Feed(harness)
    for image in [START, NEAR, *AWAY, BACK]:
        feed(image)
    assert harness.get("visited_scene") is False and "not scored, no capture pose" in gated.feedback_message


def test_the_gate_is_a_parameter():
    """revisit_turn_deg / revisit_radius: a smaller gate admits ORB's revisit earlier."""
    for turn, expect in ((300.0, False), (170.0, True)):
        scene = SceneRecog(horizon=3, revisit_turn_deg=turn, revisit_radius=0.0)
        harness = Harness(scene, gather=False)
        feed = Feed(harness)
        for image, where in HALF_WAY:
            feed_posed(feed, image, where)
        feed_posed(feed, BACK, AWAY_POSES[1])
        assert harness.get("visited_scene") is expect, turn


def test_each_frame_is_processed_once():
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    Feed(harness)(START)
    assert harness.tick() == Status.SUCCESS and scene.feedback_message == "no new frame"


def test_a_frame_without_rgb_is_not_a_revisit():
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    Feed(harness)(None)
    assert harness.get("visited_scene") is False and "no RGB" in scene.feedback_message


def test_new_loop_request_takes_a_new_query():
    scene = SceneRecog(horizon=2)
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    feed(START)
    feed(AWAY[0])
    assert "similarity" in scene.feedback_message
    harness.set("scene/new_loop", True)
    feed(AWAY[1])
    assert "new query image" in scene.feedback_message
    assert harness.get("scene/new_loop") is False


# -- the loop closed on geometry (featureless or untextured frames: ORB never fires) --------------------

DARK = START * 0  # a black image: ORB finds nothing


def loop_poses(n: int = 12, radius: float = 1.5):
    """Capture poses on a circle around BOX's centre, each facing it, starting at (0.5, 0, 1)."""
    from flie_bt.platform import VehicleState

    poses = []
    for k in range(n + 1):
        a = math.pi + 2.0 * math.pi * k / n  # the start is on the -x side of (2, 0)
        p = np.array([2.0 + radius * math.cos(a), radius * math.sin(a), 1.0])
        yaw = math.atan2(-p[1], 2.0 - p[0])
        poses.append(VehicleState(p, yaw, 0.05 * k))
    return poses


def feed_posed(feed: Feed, image, pose) -> Status:
    feed.harness.set("frame/pose", pose)
    return feed(image)


@pytest.mark.parametrize("score_frames", ["all", "gated"])
def test_featureless_frames_fire_once_the_heading_turned_a_full_loop_back_at_the_start(score_frames):
    scene = SceneRecog(score_frames=score_frames)
    harness = Harness(scene, gather=False)
    feed = Feed(harness, deferred=True)
    poses = loop_poses(12)
    feed_posed(feed, DARK, poses[0])  # I_q: featureless too
    for where in poses[1:-1]:
        feed_posed(feed, DARK, where)
        assert harness.get("visited_scene") is False
        if score_frames == "all":
            assert harness.get("scene/result").featureless and "featureless, turned" in scene.feedback_message
        else:  # nothing can be scored against a featureless I_q: not even rendered
            assert harness.get("scene/result") is None and "not scored, turned" in scene.feedback_message
    assert feed.renders == (len(poses) - 1 if score_frames == "all" else 1)
    renders = feed.renders
    feed_posed(feed, DARK, poses[-1])  # 360° turned, back at the start
    assert harness.get("visited_scene") is True and "loop closed on geometry" in scene.feedback_message
    assert harness.get("scene/result").revisit  # scored (for telemetry) even when gated
    assert feed.renders == renders + 1
    feed_posed(feed, DARK, poses[-1])  # the next frame starts the next loop
    assert "new query image" in scene.feedback_message


def test_the_geometric_closure_needs_the_start_position_and_can_be_switched_off():
    poses = loop_poses(12)
    far = list(poses)  # the last two views 2 m off to the side: turned 360° but not back yet
    for k in (-2, -1):
        far[k] = dataclasses.replace(poses[k], position=poses[k].position + np.array([0.0, 2.0, 0.0]))
    for params, images, expect in (
        ({}, far, False),
        ({"fallback_radius": 0.0}, far, True),  # heading alone
        ({"fallback_turn_deg": 0.0}, poses, False),  # rule off: never
    ):
        scene = SceneRecog(**params)
        harness = Harness(scene, gather=False)
        feed = Feed(harness)
        for where in images:
            feed_posed(feed, DARK, where)
        assert harness.get("visited_scene") is expect, params


def test_a_loop_whose_views_straddle_the_start_closes_just_past_it():
    poses = loop_poses(12)
    offset = np.array([0.0, 0.7, 0.0])  # 0.7 m from the start at 360°: never within fallback_radius
    late = [*poses[:-1], dataclasses.replace(poses[-1], position=poses[-1].position + offset)]
    late.append(dataclasses.replace(poses[-1], position=poses[-1].position + 2 * offset))  # moving away
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    for where in late[:-1]:
        feed_posed(feed, DARK, where)
    assert harness.get("visited_scene") is False
    feed_posed(feed, DARK, late[-1])
    assert harness.get("visited_scene") is True


def test_textured_frames_that_never_score_a_revisit_close_the_loop_on_geometry():
    """An untextured structure's scores stay below the threshold: the full loop still closes."""
    scene = SceneRecog(horizon=3)
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    poses = loop_poses(12)
    for where in poses[:-1]:
        feed_posed(feed, NEAR, where)  # textured, always similar, but the guard never opened
        assert harness.get("visited_scene") is False
    assert not harness.get("scene/result").featureless
    feed_posed(feed, NEAR, poses[-1])
    assert harness.get("visited_scene") is True and "loop closed on geometry" in scene.feedback_message


def test_a_loop_circling_away_from_its_start_is_complete_after_two_turns():
    """A wall's far section, circled alone after E1 crossed to it: never back at I_q's position."""
    away = np.array([6.0, 0.0, 0.0])
    lap = loop_poses(12)
    poses = [lap[0]] + [dataclasses.replace(p, position=p.position + away) for p in lap[1:] + lap[1:]]
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    for where in poses[:-1]:
        feed_posed(feed, DARK, where)
        assert harness.get("visited_scene") is False  # 360° turned, but far from I_q: not closed
    feed_posed(feed, DARK, poses[-1])  # 720°
    assert harness.get("visited_scene") is True and "without coming back to I_q" in scene.feedback_message
    off = SceneRecog(max_turn_deg=0.0)
    harness = Harness(off, gather=False)
    feed = Feed(harness)
    for where in poses:
        feed_posed(feed, DARK, where)
    assert harness.get("visited_scene") is False


# -- gated scoring: only the frames whose score can change a decision ---------------------------------


def test_gated_scoring_skips_the_frames_between_departure_and_going_round():
    """The same revisit as with every frame scored; the frames in between are judged on geometry and
    their RGB is never read (a simulated camera never renders it)."""
    lap = loop_poses(12)[:12]  # every 30° round BOX, the last at 330°
    images = [START, NEAR, *AWAY, *AWAY, *AWAY, NEAR]
    outcome = {}
    for mode in ("all", "gated"):
        scene = SceneRecog(horizon=3, score_frames=mode)
        harness = Harness(scene, gather=False)
        feed = Feed(harness, deferred=True)
        visits, scored = [], []
        for image, where in zip(images, lap, strict=True):
            feed_posed(feed, image, where)
            visits.append(harness.get("visited_scene"))
            scored.append(harness.get("scene/result") is not None)
        outcome[mode] = (visits, scored, feed.renders, scene.feedback_message)
    visits, scored, renders, message = outcome["gated"]
    assert visits == outcome["all"][0] and visits[-1] is True and "REVISIT (turned 330°" in message
    assert outcome["all"][2] == len(images)
    # I_q, then 3 frames to settle the threshold (the guard opens with the third), then none until
    # turned >= 300° (the last two poses: 300° and 330°, back near the start)
    assert scored == [False, True, True, True] + [False] * 6 + [True, True]
    assert renders == 1 + 3 + 2


def test_gated_scoring_keeps_scoring_until_the_guard_opens():
    """Frames that all look like I_q never open the guard: each is scored (the guard may still open)."""
    scene = SceneRecog(horizon=3)
    harness = Harness(scene, gather=False)
    feed = Feed(harness, deferred=True)
    for where in loop_poses(12)[:-1]:
        feed_posed(feed, NEAR, where)
    assert feed.renders == 12 and harness.get("scene/result") is not None


def test_a_query_image_replaced_before_any_candidate_is_never_rendered():
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    feed = Feed(harness, deferred=True)
    feed(START)
    harness.set("scene/new_loop", True)  # Inspect starts the loop again at once
    feed(AWAY[0])
    assert feed.renders == 0 and "new query image" in scene.feedback_message
    feed(AWAY[0])
    assert feed.renders == 2 and harness.get("scene/result").similarity == 1.0  # against AWAY[0], not START
