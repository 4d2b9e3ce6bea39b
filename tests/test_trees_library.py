"""The shipped FLIE subtrees (library/flie.yaml) driven through every branch on the scripted backend.

Each scenario runs the whole ``FlieMission`` through the CLI's run loop and records every status each node
reached: inspect (Algorithm 1), E1 after losing an engaged structure, E2 from the start, E3 after a
finished inspection (finding the next structure, or nothing), and the termination (land, outcome
'complete').
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from flie_bt import mission_run, runner
from flie_bt.backends.scripted import Box, World
from flie_bt.planning.inspection import ViewPose
from flie_bt.platform import FlightState
from flie_bt.trees import load_mission, load_mission_text
from flie_bt.trees.loader import LIBRARY_DIR, library_names

BOX = "{center: [3.0, 0.0, 1.0], size: [1.0, 1.0, 2.0], texture: 3}"


class Statuses:
    """A recorder that remembers every (node name, status) seen after a tick; ``hook`` may edit the world."""

    def __init__(self, hook=None) -> None:
        self.seen: dict[str, set[str]] = {}
        self.hook = hook
        self.events: list[str] = []

    def start(self, mission, backend, tree) -> None:
        pass

    def on_tick(self, tree, backend) -> None:
        for node in tree.root.iterate():
            self.seen.setdefault(node.name, set()).add(node.status.value)
        if self.hook is not None:
            self.hook(self, backend)

    def finish(self, outcome, interrupted, messages=()) -> None:
        self.events.append(outcome)

    def reached(self, name: str, status: str) -> bool:
        return status in self.seen.get(name, set())


def fly(boxes: str, hook=None):
    text = (
        "backend:\n  type: scripted\n  tick_period: 0.1\n  start_yaw: 3.14159\n"
        f"  boxes: [{boxes}]\n"
        "include: [flie]\n"
        "tree: FlieMission\n"
    )
    mission = load_mission_text(text, "scenario.yaml")
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    # The recorder sees the backend through the runner's safety layer; the hooks change the world itself.
    recorder = Statuses(None if hook is None else lambda rec, _seen_through: hook(rec, backend))
    result = runner.run_mission(mission, backend, display="none", recorder=recorder, max_time=2000.0)
    return result, recorder, backend


def engaged_for(steps: int) -> bool:
    storage = py_trees.blackboard.Blackboard.storage
    return bool(storage.get("/flie/engaged")) and len(storage.get("/flie/inspection/poses") or []) >= steps


def test_the_library_is_shipped_and_resolvable_by_name():
    assert "flie" in library_names()
    assert (LIBRARY_DIR / "flie.yaml").is_file()


def test_e2_then_inspect_then_e3_finds_nothing_and_the_mission_ends():
    result, seen, backend = fly(BOX)
    assert (result.outcome, result.exit_code) == ("complete", runner.EXIT_OK)
    assert seen.reached("ExploreE2", "SUCCESS")  # the structure is behind the start heading
    assert seen.reached("Approach", "SUCCESS")
    assert seen.reached("Inspect", "SUCCESS") and seen.reached("ReturnToBase", "SUCCESS")
    assert seen.reached("ExploreE3AfterInspection", "FAILURE")  # nothing else around
    assert seen.reached("TargetFound", "FAILURE") and seen.reached("FLIE", "SUCCESS")
    assert seen.reached("Land", "SUCCESS")
    assert not seen.reached("ExploreE1", "RUNNING")  # never engaged-then-lost
    assert backend.state().flight_state == FlightState.LANDED
    assert backend.min_clearance > 0.3


def test_e3_after_an_inspection_finds_the_next_structure():
    result, seen, _ = fly(BOX + ", {center: [6.5, 0.0, 1.0], size: [1.0, 1.0, 2.0], texture: 5}")
    assert result.outcome == "complete"
    assert seen.reached("ExploreE3AfterInspection", "SUCCESS")  # looking outward from the base loop
    assert seen.reached("ExploreE3AfterInspection", "FAILURE")  # ... and nothing after the second one
    assert py_trees.blackboard.Blackboard.storage["/flie/inspected/count"] == 2


def test_a_return_to_base_the_safety_layer_refuses_does_not_skip_e3():
    """Held-out gen907: the base pose came to lie too near something seen since; the refusal failed the
    Inspection sequence before E3, and the next structure, beyond the loop, was never looked for."""

    def base_inside_the_box(recorder, backend):
        storage = py_trees.blackboard.Blackboard.storage
        if engaged_for(4) and "moved" not in recorder.events:
            storage["/flie/base_pose"] = ViewPose(np.array([3.0, 0.0, 1.0]), 0.0)  # inside BOX
            recorder.events.append("moved")

    result, seen, _ = fly(
        BOX + ", {center: [6.5, 0.0, 1.0], size: [1.0, 1.0, 2.0], texture: 5}", base_inside_the_box
    )
    assert result.outcome == "complete"
    assert seen.reached("ReturnToBase", "FAILURE")  # refused: inside what the camera saw
    assert seen.reached("ExploreE3AfterInspection", "SUCCESS")  # E3 ran all the same
    assert py_trees.blackboard.Blackboard.storage["/flie/inspected/count"] == 2


def test_losing_an_engaged_structure_runs_e1_then_e2_then_e3_then_ends():
    def vanish(recorder, backend):
        if backend.world.boxes and engaged_for(4):
            backend.world = World(boxes=())
            recorder.events.append("vanished")

    result, seen, _ = fly(BOX, vanish)
    assert "vanished" in seen.events
    assert seen.reached("Inspect", "FAILURE")  # P_c empty: structure lost
    assert seen.reached("InspectionEngaged", "SUCCESS")
    assert seen.reached("ExploreE1", "FAILURE")
    assert seen.reached("ExploreE2", "FAILURE")
    assert seen.reached("ExploreE3", "FAILURE")  # backtracking finds nothing either
    assert seen.reached("FlieRound", "FAILURE") and seen.reached("Land", "SUCCESS")
    assert result.outcome == "complete"


def test_e1_re_engages_a_structure_found_in_the_forward_half_space():
    def shift(recorder, backend):
        if "shifted" not in recorder.events and engaged_for(4):
            state = backend.state()
            yaw = state.yaw + math.pi / 2 - 0.3  # beside the vehicle: out of view, within E1's sweep
            centre = state.position + 2.0 * np.array([math.cos(yaw), math.sin(yaw), 0.0])
            backend.world = World(
                boxes=(Box(center=(centre[0], centre[1], 1.0), size=(1.0, 1.0, 2.0), texture=3),)
            )
            recorder.events.append("shifted")

    result, seen, _ = fly(BOX, shift)
    assert "shifted" in seen.events
    assert seen.reached("ExploreE1", "SUCCESS")
    assert seen.reached("E1", "SUCCESS")
    assert seen.reached("Inspect", "FAILURE") and seen.reached("Inspect", "SUCCESS")  # re-engaged, finished
    assert result.outcome == "complete"


def test_nothing_anywhere_e2_and_e3_fail_and_the_vehicle_lands():
    result, seen, backend = fly("")
    assert seen.reached("StructureInView", "FAILURE")
    assert seen.reached("ExploreE2", "FAILURE") and seen.reached("ExploreE3", "FAILURE")
    assert not seen.reached("Inspect", "RUNNING")
    assert result.outcome == "complete" and backend.state().flight_state == FlightState.LANDED


@pytest.mark.parametrize("name", ["FLIE", "FlieRound", "Inspection", "Exploration", "FlieMission"])
def test_each_library_subtree_builds_on_its_own(name):
    mission = load_mission_text(f"backend: {{type: scripted}}\ninclude: [flie]\ntree: {name}\n")
    assert mission.root.name == name


def test_the_single_structure_mission_uses_the_library():
    from pathlib import Path

    mission = load_mission(Path(__file__).parent.parent / "missions" / "single_structure.yaml")
    assert "FLIE" in mission.subtrees
    flie = next(n for n in mission.root.iterate() if n.name == "FLIE")
    assert isinstance(flie, py_trees.decorators.FailureIsSuccess)
