"""The decorators a mission file offers: one table entry each, its py_trees class and the arguments it
takes (read through flie_bt.trees.decorator_args), and the timeout that runs on the backend's clock.

A new decorator is one entry in :data:`DECORATORS` (and, for an argument no decorator takes yet, one in
``DECORATOR_ARGS``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import Status


@dataclass(frozen=True)
class DecoratorSpec:
    """A decorator the format offers: its py_trees class and the keys it takes besides name/child."""

    cls: Callable[..., py_trees.behaviour.Behaviour]
    keys: tuple[str, ...] = ()
    doc: str = ""


class BackendTimeout(py_trees.decorators.Timeout):
    """py_trees' Timeout, timed on the backend's clock when setup() receives one.

    py_trees times out on the wall clock; a simulation that runs faster or slower than real time would
    then time out at the wrong moment. With ``setup(backend=...)`` the duration is backend seconds.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration: float = 5.0) -> None:
        super().__init__(name=name, child=child, duration=duration)
        self.clock: Callable[[], float] = time.monotonic

    def setup(self, **kwargs: Any) -> None:
        """Use ``backend.time`` as the clock when a backend is given."""
        backend = kwargs.get("backend")
        if backend is not None and hasattr(backend, "time"):
            self.clock = backend.time

    def initialise(self) -> None:
        """Start the countdown."""
        self.finish_time = self.clock() + self.duration
        self.feedback_message = ""

    def update(self) -> Status:
        """FAILURE (child invalidated) once the duration has passed while the child is still RUNNING."""
        now = self.clock()
        if self.decorated.status == Status.RUNNING and now > self.finish_time:
            self.feedback_message = "timed out"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = f"time still ticking ... [remaining: {self.finish_time - now:.2f}s]"
        else:
            self.feedback_message = "child finished before timeout triggered"
        return self.decorated.status


_D = py_trees.decorators
DECORATORS: dict[str, DecoratorSpec] = {
    "repeat": DecoratorSpec(_D.Repeat, ("num_success",), "repeat until num_success successes (-1: forever)"),
    "retry": DecoratorSpec(_D.Retry, ("num_failures",), "retry up to num_failures failures"),
    "timeout": DecoratorSpec(BackendTimeout, ("duration",), "FAILURE if still RUNNING after duration s"),
    "one_shot": DecoratorSpec(_D.OneShot, ("policy",), "run to completion once, then keep that status"),
    "eternal_guard": DecoratorSpec(_D.EternalGuard, ("condition",), "re-check a condition every tick"),
    "inverter": DecoratorSpec(_D.Inverter, (), "swap SUCCESS and FAILURE"),
    "success_is_failure": DecoratorSpec(_D.SuccessIsFailure),
    "success_is_running": DecoratorSpec(_D.SuccessIsRunning),
    "failure_is_success": DecoratorSpec(_D.FailureIsSuccess),
    "failure_is_running": DecoratorSpec(_D.FailureIsRunning),
    "running_is_failure": DecoratorSpec(_D.RunningIsFailure),
    "running_is_success": DecoratorSpec(_D.RunningIsSuccess),
    "pass_through": DecoratorSpec(_D.PassThrough),
    "count": DecoratorSpec(_D.Count, (), "count ticks and statuses of the child"),
    "status_to_blackboard": DecoratorSpec(_D.StatusToBlackboard, ("variable",), "write the child's status"),
    "condition": DecoratorSpec(_D.Condition, ("status",), "RUNNING until the child returns status"),
}
