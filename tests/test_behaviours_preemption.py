"""FlieBehaviour.terminate: a behaviour pre-empted while it flies holds where the vehicle is; one that
ends (SUCCESS/FAILURE), is reset after it ended, or is stopped after a landing began sends nothing."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt import keys
from flie_bt.backends.scripted import ScriptedBackend
from flie_bt.behaviours import GoTo
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.platform import FlightState, Reference
from flie_bt.testing import Harness, clean_blackboard, scripted_backend


class Flag(py_trees.behaviour.Behaviour):
    """SUCCESS once raised, FAILURE before: the higher priority that pre-empts its sibling."""

    def __init__(self) -> None:
        super().__init__("Flag")
        self.raised = False

    def update(self) -> Status:
        return Status.SUCCESS if self.raised else Status.FAILURE


class Wander(FlieBehaviour):
    """Sends one far reference and asks for a frame; RUNNING for ever."""

    READS = (keys.POSE, keys.FRAME_SEQ)
    WRITES = (keys.REFERENCE, keys.FRAME_REQUEST)

    def initialise(self) -> None:
        self.send(np.array([20.0, 0.0, 1.0]), 0.0)
        self.request_frame()

    def update(self) -> Status:
        return Status.RUNNING


class CancelsLanding(ScriptedBackend):
    """Takes a reference while landing, which ends the landing, as the PyBullet vehicle does."""

    def set_reference(self, reference: Reference) -> None:
        if self.state().flight_state == FlightState.LANDING:
            self._state = FlightState.FLYING
        super().set_reference(reference)


class ReroutedLanding(ScriptedBackend):
    """Lands as the safety layer does when the column below is blocked: flies (FLYING) to a clear spot
    first, then descends there."""

    def land(self) -> None:
        state = self.state()
        self.landing_at = np.asarray(state.position, dtype=float) + np.array([1.0, 0.0, 0.0])
        self.set_reference(Reference(self.landing_at, state.yaw))


def setup_function() -> None:
    clean_blackboard()


def air() -> ScriptedBackend:
    return scripted_backend(start=(0.0, 0.0, 1.0), flying=True, resolution=(16, 10))


def preemptable(behaviour: FlieBehaviour, backend: ScriptedBackend | None = None) -> tuple[Harness, Flag]:
    flag = Flag()
    root = py_trees.composites.Selector("Priority", memory=False, children=[flag, behaviour])
    return Harness(root, backend or air()), flag


def test_a_goto_preempted_in_flight_holds_where_the_vehicle_is():
    goto = GoTo(position=(5.0, 0.0, 1.0), timeout=0.0)
    harness, flag = preemptable(goto)
    harness.tick(20)  # 1 s at 1 m/s: under way
    backend = harness.backend
    assert goto.status == Status.RUNNING and len(backend.references) == 1
    flag.raised = True
    harness.tick()  # the Flag succeeds: the selector stops GoTo (INVALID)
    assert goto.status == Status.INVALID
    assert len(backend.references) == 2
    hold = backend.references[-1]
    assert 0.5 < hold.position[0] < 1.5  # where it was, not the target
    assert harness.get("reference") is hold and "pre-empted: holding" in goto.feedback_message
    harness.tick(40)
    np.testing.assert_allclose(backend.true_position, hold.position, atol=1e-6)  # and stays there


@pytest.mark.parametrize(
    ("params", "ends"),
    [
        ({"position": (0.5, 0.0, 1.0), "settle_time": 0.0}, Status.SUCCESS),
        ({"position": (5.0, 0.0, 1.0), "timeout": 0.5}, Status.FAILURE),
    ],
)
def test_a_behaviour_that_ends_or_is_reset_after_it_ended_sends_no_hold(params, ends):
    harness, flag = preemptable(GoTo(**params))
    assert harness.run(max_ticks=200) == ends
    assert len(harness.backend.references) == 1  # its own reference only
    flag.raised = True
    harness.tick()  # the selector resets its children: GoTo.terminate(INVALID) after it ended
    harness.tree.root.stop(Status.INVALID)
    assert len(harness.backend.references) == 1


def test_a_stop_after_the_landing_began_does_not_cancel_it():
    goto = GoTo(position=(5.0, 0.0, 1.0), timeout=0.0)
    harness, _ = preemptable(goto, CancelsLanding(start=(0.0, 0.0, 1.0), flying=True))
    harness.tick(10)
    harness.backend.land()  # someone else (the runner, GatherFrame) lands the vehicle
    harness.tree.root.stop(Status.INVALID)
    assert len(harness.backend.references) == 1
    harness.backend.advance(4.0)
    assert harness.backend.state().flight_state == FlightState.LANDED


def test_gatherframes_camera_failure_landing_stands_when_the_behaviour_behind_it_is_stopped():
    # GatherFrame holds and lands; the sequence then stops the behaviour behind it (INVALID, RUNNING).
    # The landing here flies to a clear spot first (FLYING): only /flie/reference tells that the
    # stopped behaviour's reference is no longer the one flown.
    backend = ReroutedLanding(start=(0.0, 0.0, 1.0), flying=True)
    backend.faults.no_frames = True
    wander = Wander()
    harness = Harness(wander, backend, frame={"frame_timeout": 0.5})
    harness.tick(60)  # the camera fails after 0.5 s; the hold lasts safety.hold_time (1 s), then the landing
    assert wander.status == Status.INVALID and backend.state().flight_state == FlightState.FLYING
    assert len(backend.references) == 3  # Wander's, GatherFrame's hold, the landing's spot: no hold after
    np.testing.assert_allclose(backend.references[-1].position, backend.landing_at)
    harness.tree.root.stop(Status.INVALID)  # the runner's stop: GatherFrame's own landing stands too
    assert len(backend.references) == 3
