"""End-to-end: the FLIE tree (Algorithms 1 and 2) built from the behaviours, driven by the scripted backend.

The composition is the shipped YAML library's FlieMission written in Python (and, where marked, the YAML
itself built by the mission loader). Each scenario drives one
branch: inspect (+ climb + end of inspection), E1 (structure lost mid-inspection), E2 (nothing in view
at the start), E3 (backtracking finds a second structure), and terminate (exploration exhausted: land).
"""

from __future__ import annotations

import operator

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt.behaviours import (
    ExploreE1,
    ExploreE2,
    ExploreE3,
    GatherFrame,
    GatherPose,
    GoTo,
    Inspect,
    InspectionEngaged,
    Land,
    LookBack,
    RejectTarget,
    ReturnToBase,
    SceneRecog,
    StructureInView,
    TakeOff,
)
from flie_bt.platform import FlightState, ReferenceRefusedError
from flie_bt.testing import Harness, World, box, scripted_backend

Sequence = py_trees.composites.Sequence
Selector = py_trees.composites.Selector


def flie_tree(altitude: float = 1.0) -> py_trees.behaviour.Behaviour:
    """The FLIE mission as a py_trees tree: the shipped YAML library's FlieMission, in Python.

    See docs/behaviours.md ("The FLIE tree") and flie_bt/trees/library/flie.yaml.
    """
    inspection = Sequence(
        "Inspection",
        memory=True,
        children=[
            StructureInView(),
            Sequence("InspectionStep", memory=False, children=[SceneRecog(), Inspect()]),
            py_trees.decorators.FailureIsSuccess("LookBackIfAny", LookBack()),
            ReturnToBase(),
            py_trees.decorators.FailureIsSuccess("BacktrackE3", ExploreE3(name="ExploreE3AfterInspection")),
        ],
    )
    exploration = Selector(
        "Exploration",
        memory=True,
        children=[
            Sequence("E1", memory=True, children=[InspectionEngaged(), ExploreE1()]),
            ExploreE2(),
            ExploreE3(),
        ],
    )
    target_found = py_trees.behaviours.CheckBlackboardVariableValue(
        "TargetFound",
        check=py_trees.common.ComparisonExpression("/flie/explore/target", None, operator.ne),
    )
    flie_round = Sequence(
        "FlieRound",
        memory=True,
        children=[
            Selector("InspectOrSearch", memory=True, children=[inspection, exploration]),
            target_found,
            Selector(
                "ApproachOrReject",
                memory=True,
                children=[GoTo(name="Approach", key="/flie/explore/target"), RejectTarget()],
            ),
        ],
    )
    flie = py_trees.decorators.FailureIsSuccess(
        "FLIE", py_trees.decorators.Repeat("RoundAfterRound", child=flie_round, num_success=-1)
    )
    mission = Sequence(
        "Mission",
        memory=True,
        children=[TakeOff(altitude=altitude), flie, ReturnToBase(name="ReturnHome"), Land()],
    )
    return Sequence("FlieMission", memory=False, children=[GatherPose(), GatherFrame(), mission])


def shipped_tree() -> py_trees.behaviour.Behaviour:
    """The YAML library's FlieMission (flie_bt/trees/library/flie.yaml), built by the mission loader."""
    from flie_bt.trees.loader import load_mission_text

    text = "version: 1\nbackend: {type: scripted}\ninclude: [flie]\ntree: FlieMission\n"
    return load_mission_text(text).root


def run_mission(backend, max_ticks: int = 20000, on_tick=None, tree=flie_tree) -> Harness:
    """Tick the mission until its root ends; the harness has recorded every node's events."""
    harness = Harness(tree(), backend, gather=False)

    def done(h: Harness) -> bool:
        if on_tick is not None:
            on_tick(h)
        return h.tree.root.status != Status.RUNNING

    harness.tick_until(done, max_ticks=max_ticks)
    return harness


BOX_A = box((2.0, 0.0, 0.8), (1.0, 1.0, 1.6))
BOX_B = box((-2.0, 0.0, 0.8), (1.0, 1.0, 1.6), texture=1)


def test_single_structure_inspects_all_levels_then_lands():
    backend = scripted_backend([BOX_A], start=(0.5, 0.0, 0.0))
    harness = run_mission(backend)
    assert harness.tree.root.status == Status.SUCCESS
    assert harness.get("outcome") == "complete"
    assert harness.get("inspected/count") == 1
    # inspect -> end of inspection -> return to base -> E3 finds nothing -> terminate
    assert harness.happened_in_order(
        ("StructureInView", Status.SUCCESS),
        ("Inspect", Status.SUCCESS),
        ("ReturnToBase", Status.SUCCESS),
        ("ExploreE3AfterInspection", Status.FAILURE),
        ("TargetFound", Status.FAILURE),
        ("FlieRound", Status.FAILURE),
        ("ReturnHome", Status.SUCCESS),
        ("Land", Status.SUCCESS),
    )
    assert not harness.happened("ExploreE2", Status.FAILURE)  # no spin at the base of a finished structure
    assert backend.min_clearance > 0.6  # the standoff held (d_safety 1 m, corners cut a little)
    assert backend.true_position[2] == 0.0
    np.testing.assert_allclose(backend.true_position[:2], [0.5, 0.0], atol=0.15)  # landed where it took off
    # two levels on a 1.6 m box: the base loop low enough to see its foot, and one climb
    assert harness.happened("Inspect", Status.SUCCESS)
    pois = harness.get("inspected/pois")
    assert pois[:, 2].min() < 0.7 and pois[:, 2].max() > 1.1
    assert BOX_A.distance(harness.get("base_pose").position) == pytest.approx(1.0, abs=0.05)


def test_e3_backtracking_finds_a_second_structure():
    backend = scripted_backend([BOX_A, BOX_B], start=(0.5, 0.0, 0.0))
    harness = run_mission(backend, max_ticks=40000)
    assert harness.tree.root.status == Status.SUCCESS
    assert harness.get("inspected/count") == 2
    assert harness.happened_in_order(
        ("Inspect", Status.SUCCESS),
        ("ExploreE3AfterInspection", Status.SUCCESS),
        ("Approach", Status.SUCCESS),
        ("Inspect", Status.SUCCESS),
        ("Land", Status.SUCCESS),
    )
    pois = harness.get("inspected/pois")
    assert (pois[:, 0] < -1.0).any() and (pois[:, 0] > 1.0).any()  # POIs on both boxes
    assert backend.min_clearance > 0.6


@pytest.mark.parametrize("tree", [flie_tree, shipped_tree], ids=["python", "yaml"])
def test_e2_full_turn_finds_a_structure_behind(tree):
    backend = scripted_backend([BOX_B], start=(0.0, 0.0, 0.0))  # facing +x, the box is behind (-x)
    harness = run_mission(backend, tree=tree)
    assert harness.tree.root.status == Status.SUCCESS
    assert harness.happened_in_order(
        ("StructureInView", Status.FAILURE),
        ("ExploreE2", Status.SUCCESS),
        ("Approach", Status.SUCCESS),
        ("StructureInView", Status.SUCCESS),
        ("Inspect", Status.SUCCESS),
    )
    assert harness.get("inspected/count") == 1
    assert harness.happened_in_order(("ExploreE3AfterInspection", Status.FAILURE), ("Land", Status.SUCCESS))


def test_e1_re_engages_after_the_structure_is_lost():
    backend = scripted_backend([BOX_A], start=(0.5, 0.0, 0.0))
    world = backend.world
    state: dict = {"frames": None}

    def dropout(h: Harness) -> None:
        # after ten inspection frames, the structure is out of sight for one frame (only the ground is
        # seen: a valid frame with an empty P_c). A blank frame would not do: GatherFrame drops it.
        if state["frames"] is None and h.get("inspection/pois", []) and len(h.get("inspection/pois")) == 10:
            state["frames"] = backend.frames_rendered
            backend.world = World(boxes=(), ground=world.ground)
        elif state["frames"] is not None and backend.frames_rendered > state["frames"]:
            backend.world = world

    harness = run_mission(backend, on_tick=dropout)
    assert harness.tree.root.status == Status.SUCCESS
    assert harness.happened_in_order(
        ("Inspect", Status.FAILURE),
        ("InspectionEngaged", Status.SUCCESS),
        ("ExploreE1", Status.SUCCESS),
        ("Approach", Status.SUCCESS),
        ("Inspect", Status.SUCCESS),
    )
    # re-engaged: the same structure's inspection continued (one structure, base loop kept growing)
    assert harness.get("inspected/count") == 1
    assert len(harness.get("inspected/pois")) > 20


class RefusesTheFirstApproach:
    """A test double of the safety layer's refusal: the first reference sent to the exploration target
    raises ReferenceRefusedError, as SafeBackend does when no route keeps the clearance."""

    def __init__(self, backend) -> None:
        self._backend = backend
        self.refused: np.ndarray | None = None

    def set_reference(self, reference) -> None:
        target = py_trees.blackboard.Blackboard.storage.get("/flie/explore/target")
        if self.refused is None and target is not None and np.allclose(reference.position, target.position):
            self.refused = np.asarray(target.position, dtype=float)
            raise ReferenceRefusedError("safety: no route keeps 0.50 m from what was seen (test double)")
        self._backend.set_reference(reference)

    def __getattr__(self, name):
        return getattr(self._backend, name)


@pytest.mark.parametrize("tree", [flie_tree, shipped_tree], ids=["python", "yaml"])
def test_a_refused_approach_explores_again_and_takes_the_next_structure(tree):
    side = box((0.0, 2.8, 0.8), (1.0, 1.0, 1.6), texture=2)  # left (+y), 2.3 m away
    backend = RefusesTheFirstApproach(scripted_backend([BOX_B, side], start=(0.0, 0.0, 0.0)))
    harness = run_mission(backend, max_ticks=40000, tree=tree)
    assert backend.refused is not None
    assert harness.happened_in_order(
        ("ExploreE2", Status.SUCCESS),
        ("Approach", Status.FAILURE),
        ("RejectTarget", Status.SUCCESS),
        ("ExploreE2", Status.SUCCESS),
        ("Approach", Status.SUCCESS),
        ("Inspect", Status.SUCCESS),
    )
    rejected = harness.get("explore/rejected")
    assert len(rejected) == 1 and np.allclose(rejected[0].position, backend.refused)
    assert harness.get("outcome") == "complete" and harness.get("inspected/count") >= 1


@pytest.mark.parametrize("tree", [flie_tree, shipped_tree], ids=["python", "yaml"])
def test_nothing_anywhere_terminates_at_home(tree):
    backend = scripted_backend([], start=(0.0, 0.0, 0.0))
    harness = run_mission(backend, tree=tree)
    assert harness.tree.root.status == Status.SUCCESS
    assert harness.happened_in_order(
        ("StructureInView", Status.FAILURE),
        ("InspectionEngaged", Status.FAILURE),
        ("ExploreE2", Status.FAILURE),
        ("ExploreE3", Status.FAILURE),
        ("ReturnHome", Status.SUCCESS),
        ("Land", Status.SUCCESS),
    )
    assert harness.get("explore/gains") == [] or all(g == 0 for _, g in harness.get("explore/gains"))
    np.testing.assert_allclose(backend.true_position, [0.0, 0.0, 0.0], atol=1e-6)
    assert harness.get("outcome") == "complete"


def test_a_camera_that_stops_mid_inspection_holds_and_lands():
    backend = scripted_backend([BOX_A], start=(0.5, 0.0, 0.0))

    def stall(h: Harness) -> None:
        if len(h.get("inspection/pois", [])) == 5:
            backend.faults.no_frames = True

    harness = run_mission(backend, on_tick=stall)
    assert harness.tree.root.status == Status.FAILURE
    assert harness.get("outcome").startswith("camera failed: no valid frame for 10.0 s")
    assert backend.state().flight_state == FlightState.LANDED
    assert harness.happened("GatherFrame", Status.FAILURE)
