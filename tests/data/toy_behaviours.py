"""Small behaviours for the loader and CLI tests (not the FLIE ones: those are tested on their own).

Missions name them as ``toy_behaviours:Climb`` (with tests/data on PYTHONPATH), and the in-process tests
register them under FLIE-like names (``Inspect``, ``ExploreE2``, ...) so that error messages can be
checked against a registry whose contents the tests control.
"""

from __future__ import annotations

import math

from py_trees.common import Status

from flie_bt import keys as K  # noqa: N812 - a short alias
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import REQUIRED, Parameter
from flie_bt.platform import FlightState


class Climb(FlieBehaviour):
    """Arm and take off to ``altitude``; RUNNING until flying there."""

    PARAMETERS = (Parameter("altitude", float, 1.0, "m", 0.1, 100.0, doc="take-off altitude"),)

    def initialise(self) -> None:
        self.backend.arm()
        self.backend.takeoff(self.params.altitude)

    def update(self) -> Status:
        state = self.backend.state()
        if state.flight_state == FlightState.FLYING and abs(state.position[2] - self.params.altitude) < 0.05:
            self.feedback_message = "at altitude"
            return Status.SUCCESS
        self.feedback_message = f"climbing, z={state.position[2]:.2f} m"
        return Status.RUNNING


class Descend(FlieBehaviour):
    """Land; SUCCESS (and outcome 'complete' when ``final``) once landed."""

    PARAMETERS = (Parameter("final", bool, True, doc="mark the mission complete"),)
    WRITES = (K.OUTCOME,)

    def initialise(self) -> None:
        self.backend.land()

    def update(self) -> Status:
        if self.backend.state().flight_state == FlightState.LANDED:
            if self.params.final:
                self.write(K.OUTCOME, "complete")
            return Status.SUCCESS
        return Status.RUNNING


class Standoff(FlieBehaviour):
    """A behaviour with the FLIE parameter names, for inheritance tests; always SUCCESS."""

    PARAMETERS = (
        Parameter("d_safety", float, 1.0, "m", 0.2, 20.0, doc="standoff"),
        Parameter("gamma_h", float, 0.8, "", 0.0, 0.99),
        Parameter("hfov_deg", float, 86.0, "deg", 1.0, 179.0),
        Parameter("level", int, 0, "", 0, 10),
    )
    READS = (K.POSE, K.CLOUD)
    WRITES = (K.POI,)
    NEEDS_BACKEND = False

    def update(self) -> Status:
        return Status.SUCCESS


class NeedsAltitude(FlieBehaviour):
    """A behaviour with a required parameter."""

    PARAMETERS = (
        Parameter("altitude", float, REQUIRED, "m", 0.1, 100.0),
        Parameter("yaw", float, 0.0, "rad"),
    )
    NEEDS_BACKEND = False

    def update(self) -> Status:
        return Status.SUCCESS if math.isfinite(self.params.altitude) else Status.FAILURE


TOYS = {
    "Inspect": Standoff,
    "ExploreE1": Standoff,
    "ExploreE2": Standoff,
    "TakeOff": Climb,
    "Land": Descend,
    "GoTo": NeedsAltitude,
}


class Fragile(FlieBehaviour):
    """Raises in its constructor when ``explode`` is set (a constructor check the declarations miss)."""

    PARAMETERS = (Parameter("explode", bool, False),)
    NEEDS_BACKEND = False

    def __init__(self, name: str | None = None, remappings: dict | None = None, **parameters: object) -> None:
        super().__init__(name, remappings, **parameters)
        if self.params.explode:
            raise ValueError("boom")

    def update(self) -> Status:
        return Status.SUCCESS
