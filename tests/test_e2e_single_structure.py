"""End-to-end: ``missions/single_structure.yaml`` flown in PyBullet, headless, as ``flie-bt run`` does.

One flight per module (about 20-40 s wall on a 2-core machine), judged two ways: by the run directory
the CLI's recorder leaves (``summary.json``: issue 5's metrics) and by the ground truth only the
simulation knows (:class:`~flie_bt.backends.pybullet.trace.MissionTrace`: the true vehicle position
against the world's blocks, and which behaviour was active at every tick).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flie_bt.backends.pybullet.trace import MissionTrace
from flie_bt.mission_run import backend_config, make_backend
from flie_bt.run_record import BlackboardRecorder
from flie_bt.runner import run_mission
from flie_bt.trees import load_mission

MISSION = Path(__file__).resolve().parents[1] / "missions" / "single_structure.yaml"


class Both:
    """Feed the run directory's recorder and the ground-truth trace from one run."""

    def __init__(self, *recorders: Any) -> None:
        self.recorders = recorders

    def start(self, mission: Any, backend: Any, tree: Any) -> None:
        for r in self.recorders:
            r.start(mission, backend, tree)

    def on_tick(self, tree: Any, backend: Any) -> None:
        for r in self.recorders:
            r.on_tick(tree, backend)

    def finish(self, outcome: str, interrupted: bool, messages=()) -> None:
        for r in self.recorders:
            r.finish(outcome, interrupted, messages)


def fly(mission_path: Path, out: Path, seed: int | None = None, max_time: float | None = None) -> dict:
    """Fly a mission; the run result, the trace, the summary and the backend's failure and stats."""
    mission = load_mission(mission_path)
    backend = make_backend(backend_config(mission, seed=seed))
    recorder = BlackboardRecorder(out, {"mission": str(mission_path)}, plots=False)
    trace = MissionTrace()
    try:
        result = run_mission(
            mission, backend, display="none", recorder=Both(recorder, trace), max_time=max_time
        )
        failure, stats = backend.failure, backend.stats
    finally:
        backend.close()
    summary = json.loads((out / "summary.json").read_text())
    return {"result": result, "trace": trace, "summary": summary, "failure": failure, "stats": stats}


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return fly(MISSION, tmp_path_factory.mktemp("single") / "run")


def test_the_mission_completes(flight: dict) -> None:
    assert flight["result"].outcome == "complete"
    assert flight["result"].exit_code == 0
    assert flight["summary"]["outcome"] == "complete"


def test_no_collision_and_clearance_of_half_a_metre(flight: dict) -> None:
    assert flight["failure"] is None
    assert flight["summary"]["collisions"] == 0
    assert flight["trace"].min_clearance() >= 0.5  # ground truth: true position vs the world's blocks
    assert flight["summary"]["min_clearance_m"] >= 0.5


def test_standoff_error_while_inspecting(flight: dict) -> None:
    """The paper reports 0.0464 m; the recorder's definition (distance to the POI) and the truth's."""
    assert flight["summary"]["standoff_error_mean_m"] <= 0.05
    assert flight["trace"].true_standoff_error(1.0) <= 0.05


def test_the_flie_sequence_of_the_paper(flight: dict) -> None:
    """E2 finds the structure, it is inspected, return to base, E3 looks outward, land."""
    seq = flight["trace"].sequence()
    order = [seq.index(b) for b in ("TakeOff", "ExploreE2", "Inspect", "ReturnToBase", "ExploreE3", "Land")]
    assert order == sorted(order), seq
    assert "ExploreE1" not in seq  # nothing is lost mid-inspection on the mock-up


def test_scene_recognition_climbs_one_level_two_loops(flight: dict) -> None:
    """Each loop is closed by a revisit: the first climbs, the second ends the inspection (the end test
    is judged when a loop is complete)."""
    trace = flight["trace"]
    assert trace.revisits == 2
    assert max(trace.level) == 1
    assert flight["summary"]["loops"] == 2


def test_the_structure_is_inspected(flight: dict) -> None:
    summary = flight["summary"]
    assert summary["structures_inspected"] == summary["structures_total"] == 1
    assert summary["coverage"] >= 0.9
    assert summary["volume_m3"] == pytest.approx(summary["volume_truth_m3"], rel=0.15)  # issue 5
    assert set(flight["trace"].inspected_structures(1.0)) == {"mockup"}


def test_the_nmpc_never_failed(flight: dict) -> None:
    assert flight["stats"].nmpc_failures == 0


def test_a_seed_repeats_the_flight(tmp_path: Path) -> None:
    """Same seed, same flight (the first 20 s: take-off and E2)."""
    a = fly(MISSION, tmp_path / "a", seed=3, max_time=20.0)["trace"]
    b = fly(MISSION, tmp_path / "b", seed=3, max_time=20.0)["trace"]
    assert a.behaviour == b.behaviour
    np.testing.assert_array_equal(np.array(a.true_position), np.array(b.true_position))
