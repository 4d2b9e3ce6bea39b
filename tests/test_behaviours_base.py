"""FlieBehaviour: parameters, keys with remapping, the backend, and exceptions turned into FAILURE."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours.base import Arrival, FlieBehaviour
from flie_bt.behaviours.parameters import Parameter, ParameterError
from flie_bt.platform import FlightState, VehicleState
from flie_bt.testing import Harness, clean_blackboard, scripted_backend


class Doubler(FlieBehaviour):
    """Writes twice the x of the pose to /flie/poi; raises on demand."""

    PARAMETERS = (
        Parameter("factor", float, 2.0, "", 0.0, 10.0, doc="Multiplier."),
        Parameter(
            "explode", str, "", choices=("", "initialise", "update", "terminate"), doc="Where to raise."
        ),
    )
    READS = (keys.POSE,)
    WRITES = (keys.POI,)

    def initialise(self) -> None:
        if self.params.explode == "initialise":
            raise RuntimeError("boom in initialise")

    def update(self) -> Status:
        if self.params.explode == "update":
            raise ValueError("boom in update")
        self.write(keys.POI, self.pose().position * self.params.factor)
        self.feedback_message = "doubled"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self.params.explode == "terminate":
            raise RuntimeError("boom in terminate")


class Child(Doubler):
    """A subclass calling super().update(): the guard must not double-report."""

    def update(self) -> Status:
        return super().update()


def setup_function() -> None:
    clean_blackboard()


def test_parameters_are_validated_and_exposed():
    d = Doubler(factor=3)
    assert d.params.factor == 3.0 and d.parameters["explode"] == ""
    assert d.name == "Doubler"
    with pytest.raises(ParameterError, match="did you mean 'factor'"):
        Doubler(facter=3)


def test_update_writes_through_the_declared_key():
    harness = Harness(Doubler(), scripted_backend(start=(1.5, 0, 1), flying=True, resolution=(16, 10)))
    assert harness.tick() == Status.SUCCESS
    np.testing.assert_allclose(harness.get("poi"), [3.0, 0.0, 2.0])


@pytest.mark.parametrize(("where", "cls"), [("update", Doubler), ("initialise", Doubler), ("update", Child)])
def test_an_exception_becomes_failure_with_the_error_in_the_feedback(where, cls):
    behaviour = cls(explode=where)
    harness = Harness(behaviour, scripted_backend(flying=True, resolution=(16, 10)))
    assert harness.tick() == Status.FAILURE
    assert f"error in {where}" in behaviour.feedback_message and "boom" in behaviour.feedback_message
    assert isinstance(behaviour.last_error, (RuntimeError, ValueError))
    # the tree survives and can tick again
    assert harness.tick() == Status.FAILURE


def test_terminate_errors_are_logged_not_raised():
    behaviour = Doubler(explode="terminate")
    harness = Harness(behaviour, scripted_backend(flying=True, resolution=(16, 10)))
    assert harness.tick() == Status.SUCCESS
    assert isinstance(behaviour.last_error, RuntimeError)


def test_remapping_moves_storage_and_accepts_short_names():
    behaviour = Doubler(remappings={"poi": "/uav2/poi"})
    harness = Harness(behaviour, scripted_backend(start=(1, 1, 1), flying=True, resolution=(16, 10)))
    harness.tick()
    assert py_trees.blackboard.Blackboard.exists("/uav2/poi")
    assert not py_trees.blackboard.Blackboard.exists("/flie/poi")
    assert behaviour.storage_name(keys.POI) == "/uav2/poi"
    with pytest.raises(ValueError, match="undeclared"):
        Doubler(remappings={"cloud": "/x/cloud"})


def test_setup_needs_a_backend():
    with pytest.raises(RuntimeError, match="backend"):
        Doubler().setup()


def test_missing_pose_says_what_to_do():
    behaviour = Doubler()
    harness = Harness(behaviour, scripted_backend(flying=True, resolution=(16, 10)), gather=False)
    assert harness.tick() == Status.FAILURE
    assert "GatherPose" in behaviour.feedback_message


def test_read_default_and_missing_key():
    behaviour = Doubler()
    assert behaviour.read(keys.POI, None) is None
    with pytest.raises(KeyError, match="/flie/poi"):
        behaviour.read(keys.POI)


def _state(x: float, yaw: float, t: float) -> VehicleState:
    return VehicleState(np.array([x, 0.0, 1.0]), yaw, t, flight_state=FlightState.FLYING)


def test_arrival_needs_tolerance_for_the_settle_time():
    arrival = Arrival(0.1, 0.05, 0.3)
    target = np.array([0.0, 0.0, 1.0])
    assert not arrival.update(_state(0.5, 0.0, 0.0), target, 0.0)  # too far
    assert not arrival.update(_state(0.05, 0.0, 0.1), target, 0.0)  # inside, settling starts
    assert not arrival.update(_state(0.05, 0.0, 0.3), target, 0.0)
    assert arrival.update(_state(0.05, 0.0, 0.4), target, 0.0)
    assert not arrival.update(_state(0.0, 0.2, 0.5), target, 0.0)  # yaw off resets
    assert arrival.update(_state(0.0, 0.0, 0.6), target, None) is False  # settling again
    assert arrival.errors(_state(0.0, math.pi - 0.01, 0), target, -math.pi + 0.01)[1] == pytest.approx(0.02)
