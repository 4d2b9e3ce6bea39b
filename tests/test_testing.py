"""flie_bt.testing: the harness users test their behaviours with (and the README example)."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours import FlieBehaviour, GoTo, Parameter
from flie_bt.testing import Harness, box, clean_blackboard, scripted_backend


class TooClose(FlieBehaviour):
    """A user's condition: SUCCESS when the nearest point of P_c is closer than min_distance."""

    PARAMETERS = (Parameter("min_distance", float, 1.0, "m", 0.0, 10.0, doc="Alarm distance."),)
    READS = (keys.CLOUD, keys.POSE)

    def update(self) -> Status:
        cloud, here = self.read(keys.CLOUD), self.pose().position
        d = float(np.min(np.linalg.norm(cloud - here, axis=1))) if len(cloud) else np.inf
        self.feedback_message = f"nearest point {d:.2f} m"
        return Status.SUCCESS if d < self.params.min_distance else Status.FAILURE


# The README example, verbatim.
def test_too_close_fires_near_a_wall():
    backend = scripted_backend([box(center=(1.3, 0, 1), size=(0.2, 4, 2))], start=(0, 0, 1), flying=True)
    harness = Harness(TooClose(min_distance=2.0), backend, blackboard={"frame/request": True})
    harness.tick_until(Status.SUCCESS, max_ticks=10)
    assert harness.feedback == "nearest point 1.20 m"


def test_the_harness_puts_the_gatherers_in_front_and_advances_time():
    harness = Harness(TooClose())
    assert [c.name for c in harness.root.children] == ["GatherPose", "GatherFrame", "TooClose"]
    assert harness.tick(3) == Status.FAILURE
    assert harness.backend.time() == pytest.approx(0.15)
    assert harness.get("pose").stamp == pytest.approx(0.10)  # gathered before the last advance
    assert [r.tick for r in harness.history] == [1, 2, 3] and harness.statuses() == [Status.FAILURE] * 3
    assert "TooClose" in harness.ascii() and "GatherPose" in harness.ascii()


def test_tick_until_reports_the_wrong_ending_and_the_timeout():
    harness = Harness(TooClose())
    with pytest.raises(AssertionError, match="expected SUCCESS, got FAILURE: nearest point inf m"):
        harness.tick_until(Status.SUCCESS)
    slow = Harness(GoTo(position=(100.0, 0.0, 1.0), timeout=0.0))
    with pytest.raises(AssertionError, match="not done after 5 ticks"):
        slow.tick_until(Status.SUCCESS, max_ticks=5)
    assert slow.status == Status.RUNNING


def test_run_predicates_and_assertions():
    harness = Harness(GoTo(position=(0.3, 0.0, 1.0)), tick_period=0.1)
    assert harness.run() == Status.SUCCESS
    harness.assert_status(Status.SUCCESS, contains="reached")
    with pytest.raises(AssertionError):
        harness.assert_status(Status.FAILURE)
    harness2 = Harness(GoTo(position=(1.0, 0.0, 1.0)))
    harness2.tick_until(lambda h: h.backend.time() >= 0.5)
    assert harness2.status == Status.RUNNING


def test_blackboard_access_by_short_or_absolute_name_and_cleaning():
    harness = Harness(TooClose(), blackboard={"engaged": True, "/other/x": 1})
    assert harness.get("engaged") is True and harness.get("/flie/engaged") is True
    assert harness.get("/other/x") == 1
    assert harness.get("missing", None) is None
    with pytest.raises(KeyError):
        harness.get("missing")
    Harness(TooClose())  # clean=True by default: a new harness starts from an empty blackboard
    assert not py_trees.blackboard.Blackboard.exists("/flie/engaged")
    harness.set("engaged", False)
    Harness(TooClose(), clean=False)
    assert py_trees.blackboard.Blackboard.exists("/flie/engaged")
    clean_blackboard()
    assert not py_trees.blackboard.Blackboard.exists("/flie/engaged")


def test_a_subtree_with_its_own_gatherers():
    from flie_bt.behaviours import GatherPose

    root = py_trees.composites.Sequence(
        "Mine", memory=False, children=[GatherPose(), GoTo(position=(0.2, 0, 1))]
    )
    harness = Harness(root, gather=False)
    assert harness.run() == Status.SUCCESS
    assert harness.root is root


def test_events_record_each_node_ending_for_branch_tests():
    root = py_trees.composites.Selector(
        "Pick",
        memory=False,
        children=[py_trees.behaviours.Failure(name="No"), GoTo(name="Hop", position=(0.2, 0.0, 1.0))],
    )
    harness = Harness(root)
    assert harness.run() == Status.SUCCESS
    assert harness.happened("No", Status.FAILURE) and harness.happened("Hop", Status.SUCCESS)
    assert harness.happened_in_order(
        ("No", Status.FAILURE), ("Hop", Status.SUCCESS), ("Pick", Status.SUCCESS)
    )
    assert not harness.happened_in_order(("Hop", Status.SUCCESS), ("No", Status.FAILURE))
    assert harness.events.count(("No", Status.FAILURE)) == 1  # the same ending on consecutive ticks: once
    assert Harness(GoTo(position=(0.2, 0.0, 1.0)), record=False).events == []
