"""LookBack: after a structure, fly to what was seen and never in P_c; skip what is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours import LookBack
from flie_bt.planning.inspection import ViewPose
from flie_bt.platform import ReferenceRefusedError
from flie_bt.testing import Harness, box, scripted_backend

BOX = box((3.0, 0.0, 0.8), (2.0, 2.0, 1.6))  # faces at x = 2 and x = 4, y = -1 and y = 1
RING = [ViewPose(np.array((x, y, 1.0)), 0.0) for x, y in ((1.0, -2.0), (5.0, -2.0), (5.0, 2.0), (1.0, 2.0))]


def far_face() -> np.ndarray:
    """The box's +x face (x = 4), as a frame from 2.5 m would see it: beyond P_c's 1.5 m."""
    yy, zz = np.meshgrid(np.arange(-0.95, 1.0, 0.1), np.arange(0.45, 1.6, 0.1))
    return np.column_stack([np.full(yy.size, 4.02), yy.ravel(), zz.ravel()])


def harness_with(backend, seen_twice: np.ndarray, **parameters) -> Harness:
    harness = Harness(LookBack(**parameters), backend, blackboard={"inspection/poses": RING})
    ledger = harness.get("surfaces")
    for _ in range(2):
        ledger.add_frame(np.array([6.5, 0.0, 1.0]), seen_twice, np.zeros((0, 3)))
    return harness


def test_what_was_seen_and_never_inspected_is_flown_to_and_taken_into_p_c():
    b = scripted_backend([BOX], start=(5.0, -2.0, 1.0), flying=True, resolution=(160, 100))  # a clear path
    harness = harness_with(b, far_face())
    assert harness.tick_until(Status.SUCCESS, max_ticks=4000) == Status.SUCCESS
    assert harness.feedback.startswith("looked back: ")
    view = b.references[-1]
    assert view.position[0] == pytest.approx(5.05, abs=0.06)  # d_safety out from the +x face
    assert math.cos(view.yaw) == pytest.approx(-1.0, abs=0.01)  # facing it
    missed, _ = harness.get("surfaces").uninspected(min_frames=2)
    assert len(missed) < 0.2 * len(far_face())  # the frames there put it into P_c


def test_nothing_missed_succeeds_at_once_without_flying():
    b = scripted_backend([BOX], start=(1.0, 0.0, 1.0), flying=True, resolution=(160, 100))
    harness = harness_with(b, np.zeros((0, 3)))
    assert harness.tick() == Status.SUCCESS and b.references == []
    assert harness.feedback == "looked back: 0 of 0 view(s) flown"


def test_outside_the_base_loop_is_a_neighbour_not_looked_at():
    b = scripted_backend([BOX], start=(1.0, 0.0, 1.0), flying=True, resolution=(160, 100))
    neighbour = far_face() + np.array([4.0, 0.0, 0.0])  # x = 8: outside the ring
    assert harness_with(b, neighbour).tick() == Status.SUCCESS and b.references == []


class RefusesAll:
    """A test double of the safety layer that refuses every reference."""

    def __init__(self, backend):
        self._backend, self.refused = backend, 0

    def set_reference(self, reference) -> None:
        self.refused += 1
        raise ReferenceRefusedError("safety: no route (test double)")

    def __getattr__(self, name: str):
        return getattr(self._backend, name)


def test_a_refused_view_is_skipped():
    b = RefusesAll(scripted_backend([BOX], start=(1.0, 0.0, 1.0), flying=True, resolution=(160, 100)))
    harness = harness_with(b, far_face())
    assert harness.tick() == Status.SUCCESS and b.refused >= 1
    assert harness.feedback.startswith("looked back: 0 of ")
