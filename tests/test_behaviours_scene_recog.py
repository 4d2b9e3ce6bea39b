"""SceneRecog: the query image at the start of each loop, a revisit after leaving, a new loop after."""

from __future__ import annotations

import math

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
