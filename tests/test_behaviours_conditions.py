"""StructureInView and InspectionEngaged."""

from __future__ import annotations

import re

import numpy as np
from py_trees.common import Status

from flie_bt.behaviours import InspectionEngaged, StructureInView
from flie_bt.testing import Harness, box, scripted_backend

WALL = box((2.0, 0.0, 1.0), (0.2, 4.0, 2.0))


def test_structure_in_view_waits_for_a_fresh_frame_then_succeeds():
    b = scripted_backend([WALL], start=(1.0, 0.0, 1.0), flying=True, resolution=(64, 40))
    s = StructureInView()
    harness = Harness(s, b)
    assert harness.tick() == Status.RUNNING and s.feedback_message == "waiting for a fresh frame"
    assert harness.tick() == Status.SUCCESS and "structure in view" in s.feedback_message
    assert b.frames_rendered == 1


def test_nothing_in_view_or_too_few_points_fails():
    b = scripted_backend([WALL], start=(1.0, 0.0, 1.0), start_yaw=np.pi, flying=True, resolution=(64, 40))
    harness = Harness(StructureInView(), b)
    assert harness.run() == Status.FAILURE and harness.feedback == "no structure in view (0 points < 1)"
    b = scripted_backend([WALL], start=(1.0, 0.0, 1.0), flying=True, resolution=(64, 40))
    harness = Harness(StructureInView(min_points=100000), b)
    assert harness.run() == Status.FAILURE
    assert re.fullmatch(r"no structure in view \(\d+ points < 100000\)", harness.feedback), harness.feedback


def test_inspected_structures_do_not_count():
    b = scripted_backend([WALL], start=(1.0, 0.0, 1.0), flying=True, resolution=(64, 40))
    pois = np.array([[1.9, y, 1.0] for y in np.linspace(-2, 2, 12)])
    harness = Harness(StructureInView(), b, blackboard={"inspected/pois": pois})
    assert harness.run() == Status.FAILURE and harness.feedback == "no structure in view (0 points < 1)"
    harness = Harness(StructureInView(exclude_radius=0.0), b, blackboard={"inspected/pois": pois})
    assert harness.run() == Status.SUCCESS


def test_without_fresh_it_judges_the_cloud_on_the_blackboard():
    harness = Harness(StructureInView(fresh=False), blackboard={"cloud": np.ones((5, 3))})
    assert harness.tick() == Status.SUCCESS


def test_inspection_engaged_reads_the_flag():
    assert Harness(InspectionEngaged()).tick() == Status.FAILURE
    assert Harness(InspectionEngaged(), blackboard={"engaged": True}).tick() == Status.SUCCESS
    assert Harness(InspectionEngaged(), blackboard={"engaged": False}).tick() == Status.FAILURE
