"""The run loop (flie_bt.runner): Ctrl-C, the time limit, the outcome and the display (scripted backend)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import py_trees
import pytest

sys.path.insert(0, str(Path(__file__).parent / "data"))
from toy_behaviours import TOYS

from flie_bt import mission_run, runner
from flie_bt.platform import FlightState
from flie_bt.trees import default_registry, load_mission_text

MISSION = """
backend: {type: scripted, tick_period: 0.1}
tree:
  sequence:
    name: Mission
    children:
      - toy_behaviours:Climb: {name: TakeOff, altitude: 1.0}
      - Running: {name: Forever}
"""


class InterruptingObserver:
    """A RunObserver test double: interrupts the run (as Ctrl-C would) at a given tick, records the calls."""

    def __init__(self, interrupt_at: int | None = None) -> None:
        self.interrupt_at = interrupt_at
        self.ticks = 0
        self.started = False
        self.finished: tuple[str, bool] | None = None

    def start(self, mission, backend, tree):
        self.started = True

    def on_tick(self, tree, backend):
        self.ticks += 1
        if self.ticks == self.interrupt_at:
            raise KeyboardInterrupt

    def finish(self, outcome, interrupted, messages=()):
        self.finished = (outcome, interrupted)
        self.messages = list(messages)


def scripted_run(text: str, **kwargs):
    mission = load_mission_text(text, "m.yaml", default_registry(TOYS))
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    stream = open(os.devnull, "w")  # noqa: SIM115 - closed below
    try:
        return runner.run_mission(mission, backend, stream=stream, **kwargs), backend
    finally:
        stream.close()


def test_ctrl_c_holds_lands_and_lets_the_recorder_save():
    recorder = InterruptingObserver(interrupt_at=40)  # 4 s in: flying at 1 m
    result, backend = scripted_run(MISSION, recorder=recorder)
    assert result.interrupted and result.outcome == "interrupted" and result.exit_code == runner.EXIT_FAILED
    assert recorder.started and recorder.finished == ("interrupted", True)
    assert "landed" in result.messages
    assert backend.state().flight_state == FlightState.LANDED
    assert backend.references[-1].position[2] == pytest.approx(1.0, abs=0.05)  # held where it was


def test_the_mission_time_limit_fails_the_mission_and_lands():
    result, backend = scripted_run(MISSION, max_time=5.0)
    assert (result.outcome, result.exit_code) == ("timeout", runner.EXIT_FAILED)
    assert backend.state().flight_state == FlightState.LANDED


def test_a_stopped_flight_holds_first_and_the_runners_hold_and_land_follows():
    # The time limit stops the tree while GoTo flies: GoTo's terminate holds, then the runner holds and
    # lands; the landing wins (nothing the tree does comes after it).
    text = """
backend: {type: scripted, tick_period: 0.1}
tree:
  sequence:
    memory: false
    children:
      - GatherPose
      - sequence:
          children:
            - TakeOff: {altitude: 1.0}
            - GoTo: {name: Far, position: [30.0, 0.0, 1.0], timeout: 0}
"""
    mission = load_mission_text(text, "m.yaml", default_registry())  # the real GoTo, not the toy
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    with open(os.devnull, "w") as stream:
        result = runner.run_mission(mission, backend, stream=stream, max_time=6.0)
    assert result.outcome == "timeout" and "landed" in result.messages
    far, goto_hold, runner_hold = backend.references
    assert far.position[0] == 30.0
    assert 2.0 < goto_hold.position[0] < 4.0
    np.testing.assert_allclose(runner_hold.position, goto_hold.position)
    assert backend.state().flight_state == FlightState.LANDED
    np.testing.assert_allclose(backend.true_position[:2], runner_hold.position[:2], atol=1e-6)


def test_the_outcome_key_decides_over_the_root_status():
    text = MISSION.replace(
        "- Running: {name: Forever}", "- SetBlackboardVariable: {variable: /flie/outcome, value: crashed}"
    )
    result, _ = scripted_run(text)
    assert result.status == py_trees.common.Status.SUCCESS
    assert (result.outcome, result.exit_code) == ("crashed", runner.EXIT_FAILED)


def test_tree_log_and_tty_display(tmp_path):
    import io

    mission = load_mission_text(
        MISSION.replace("Running: {name: Forever}", "Success"), "m.yaml", default_registry(TOYS)
    )
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    stream = io.StringIO()
    result = runner.run_mission(mission, backend, stream=stream, tty=True, tree_log=tmp_path / "tree.log")
    assert result.exit_code == runner.EXIT_OK
    text = stream.getvalue()
    assert "\x1b[1A\x1b[2K" in text  # redrawn in place on a terminal (the cursor goes back up)
    assert "--- t=" not in text and "runner  landed" in text  # the live view, not the log format
    assert (tmp_path / "tree.log").read_text().count("--- t=") == result.snapshots


def test_ctrl_c_terminates_the_running_behaviours():
    class Keep(InterruptingObserver):
        def start(self, mission, backend, tree):
            super().start(mission, backend, tree)
            self.tree = tree

    recorder = Keep(interrupt_at=40)
    result, _ = scripted_run(MISSION, recorder=recorder)
    assert result.status == py_trees.common.Status.RUNNING  # as it was when stopped
    assert {node.status for node in recorder.tree.root.iterate()} == {py_trees.common.Status.INVALID}


def test_each_safety_intervention_is_a_message_and_counted_on_the_blackboard():
    from flie_bt.keys import SAFETY_INTERVENTIONS
    from flie_bt.runner import _intervention_sink

    py_trees.blackboard.Blackboard.storage.clear()
    messages: list[str] = []
    sink = _intervention_sink(messages)
    assert py_trees.blackboard.Blackboard.storage[SAFETY_INTERVENTIONS.name] == 0
    sink("safety t=3.00 reroute: blocked by a seen obstacle at (2.05, 0.00, 1.00)")
    sink("safety t=4.00 stop: blocked by a seen obstacle at (2.05, 0.10, 1.00)")
    assert py_trees.blackboard.Blackboard.storage[SAFETY_INTERVENTIONS.name] == 2
    assert messages == [
        "safety t=3.00 reroute: blocked by a seen obstacle at (2.05, 0.00, 1.00)",
        "safety t=4.00 stop: blocked by a seen obstacle at (2.05, 0.10, 1.00)",
    ]
