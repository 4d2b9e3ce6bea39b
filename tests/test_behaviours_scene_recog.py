"""SceneRecog: the query image at the start of each loop, a revisit after leaving, a new loop after."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from py_trees.common import Status

from flie_bt.behaviours import SceneRecog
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
    """Publishes images as if GatherFrame had captured them."""

    def __init__(self, harness: Harness) -> None:
        self.harness = harness
        self.seq = 0

    def __call__(self, image) -> Status:
        self.seq += 1
        self.harness.set("frame/seq", self.seq)
        self.harness.set("rgb", image)
        return self.harness.tick()


def test_a_loop_query_departure_revisit_and_next_loop():
    scene = SceneRecog(horizon=3)
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    assert feed(START) == Status.SUCCESS and "new query image" in scene.feedback_message
    assert harness.get("visited_scene") is False
    feed(NEAR)
    assert harness.get("visited_scene") is False  # just after I_q: cannot fire
    for image in AWAY:
        feed(image)
        assert harness.get("visited_scene") is False
    result = harness.get("scene/result")
    assert result.departed and result.similarity < result.threshold
    feed(BACK)
    assert harness.get("visited_scene") is True and "REVISIT" in scene.feedback_message
    assert harness.get("scene/result").revisit
    feed(NEAR)  # the next frame starts the next loop
    assert "new query image" in scene.feedback_message and harness.get("visited_scene") is False
    assert harness.get("scene/seq") == feed.seq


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


# -- featureless frames (issue 7): the heading-turned-through rule --------------------------------------

DARK = START * 0  # a black image: ORB finds nothing


def loop_poses(n: int = 12, radius: float = 1.5):
    """Capture poses on a circle around BOX's centre, each facing it, starting at (0.5, 0, 1)."""
    from flie_bt.backends.base import VehicleState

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


def test_featureless_frames_fire_once_the_heading_turned_a_full_loop_back_at_the_start():
    scene = SceneRecog()
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    poses = loop_poses(12)
    feed_posed(feed, DARK, poses[0])  # I_q: featureless too
    for pose in poses[1:-1]:
        feed_posed(feed, DARK, pose)
        assert harness.get("visited_scene") is False
        assert harness.get("scene/result").featureless and "featureless, turned" in scene.feedback_message
    feed_posed(feed, DARK, poses[-1])  # 360° turned, back at the start
    assert harness.get("visited_scene") is True and "REVISIT (heading rule)" in scene.feedback_message
    assert harness.get("scene/result").revisit
    feed_posed(feed, DARK, poses[-1])  # the next frame starts the next loop
    assert "new query image" in scene.feedback_message


def test_the_heading_rule_needs_the_start_position_and_can_be_switched_off():
    poses = loop_poses(12)
    far = list(poses)
    far[-1] = dataclasses.replace(poses[-1], position=poses[-1].position + np.array([0.0, 0.8, 0.0]))
    for params, images, expect in (
        ({}, far, False),  # turned 360° but 0.8 m from the start: not yet
        ({"fallback_radius": 0.0}, far, True),  # heading alone
        ({"fallback_turn_deg": 0.0}, poses, False),  # rule off: never
    ):
        scene = SceneRecog(**params)
        harness = Harness(scene, gather=False)
        feed = Feed(harness)
        for pose in images:
            feed_posed(feed, DARK, pose)
        assert harness.get("visited_scene") is expect, params


def test_frames_with_features_are_judged_by_orb_alone():
    scene = SceneRecog(horizon=3)
    harness = Harness(scene, gather=False)
    feed = Feed(harness)
    poses = loop_poses(4)
    for pose in poses:
        feed_posed(feed, NEAR, pose)  # textured, always similar, but the guard never opened
    assert not harness.get("scene/result").featureless
    assert harness.get("visited_scene") is False
