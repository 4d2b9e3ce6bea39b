"""End-to-end: the stock single-structure mission pointed at the L-shaped building of issue 13, in PyBullet.

The loop runs along wing B's inner face into the inner corner, where wing A stands across its path beside
the camera: without the seen-space layer the stock mission passes 0.35 m from wing A there (measured on
this world with ``safety: {seen_space: false}``); with the layer alone its references into the corner were
refused again and again until the time limit. Now the view pose keeps d_safety from the seen wing A too
(``SensorFrame.obstacles``, planning.standoff), the view turns to it, and the loop follows wing A round
the building: the mission completes. One flight for the module.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flie_bt.backends.pybullet.trace import MissionTrace
from flie_bt.mission_run import backend_config, make_backend
from flie_bt.report.telemetry import read_telemetry
from flie_bt.run_record import BlackboardRecorder
from flie_bt.runner import run_mission
from flie_bt.trees import load_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_structure.yaml"
WORLD = ROOT / "missions" / "worlds" / "l_building.yaml"


class Both:
    def __init__(self, *recorders) -> None:
        self.recorders = recorders

    def start(self, mission, backend, tree) -> None:
        for r in self.recorders:
            r.start(mission, backend, tree)

    def on_tick(self, tree, backend) -> None:
        for r in self.recorders:
            r.on_tick(tree, backend)

    def finish(self, outcome, interrupted, messages=()) -> None:
        for r in self.recorders:
            r.finish(outcome, interrupted, messages)


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("l_building") / "run"
    mission = load_mission(MISSION)
    config = backend_config(mission)
    config.raw["backend"]["world"] = str(WORLD)  # the stock mission, another world
    backend = make_backend(config)
    recorder = BlackboardRecorder(out, {"mission": str(MISSION), "world": str(WORLD)}, plots=False)
    trace = MissionTrace()
    try:
        result = run_mission(mission, backend, display="none", recorder=Both(recorder, trace))
        failure = backend.failure
        world = backend.world
    finally:
        backend.close()
    return {
        "result": result,
        "failure": failure,
        "trace": trace,
        "world": world,
        "summary": json.loads((out / "summary.json").read_text()),
        "info": json.loads((out / "run.json").read_text()),
        "telemetry": read_telemetry(out / "telemetry.csv"),
    }


def test_the_l_building_is_flown_without_touching_it(flight: dict) -> None:
    assert flight["failure"] is None, flight["failure"]
    assert flight["summary"]["collisions"] == 0
    assert flight["summary"]["min_clearance_m"] >= 0.5  # the true clearance


def test_the_loop_turns_into_the_inner_corner_and_completes(flight: dict) -> None:
    summary, tel = flight["summary"], flight["telemetry"]
    assert flight["result"].outcome == "complete"
    assert summary["coverage"] >= 0.95  # the side coverage
    inspecting = np.array(["Inspect" in str(b) for b in tel["behaviour"]])
    positions = np.stack([tel["x"], tel["y"]], axis=1)[inspecting]
    # d_safety off both walls of the inner corner (wing B's inner face x = 2.8, wing A's face y = 0.3) ...
    corner = positions[(positions[:, 0] > 3.4) & (positions[:, 0] < 4.2) & (positions[:, 1] > 0.9)]
    corner = corner[corner[:, 1] < 1.7]
    assert len(corner) > 0
    # ... then along wing A's face, beyond the corner, at the standoff (1.3: d_safety from y = 0.3)
    along_a = positions[(positions[:, 0] > 4.4) & (positions[:, 0] < 5.0) & (positions[:, 1] > 0.3)]
    assert len(along_a) > 0 and np.all(np.abs(along_a[:, 1] - 1.3) < 0.2)


def test_every_intervention_is_said_in_the_messages_and_the_telemetry(flight: dict) -> None:
    summary, info, tel = flight["summary"], flight["info"], flight["telemetry"]
    lines = [m for m in info.get("messages", []) if m.startswith("safety t=")]
    assert len(lines) == summary["safety_interventions"]
    marks = [m for v in tel["safety"] for m in str(v).split(";") if m]
    assert len(marks) == summary["safety_interventions"]


def test_the_vehicle_kept_off_every_block_all_the_way(flight: dict) -> None:
    world = flight["world"]
    positions = np.array(flight["trace"].true_position)
    assert len(positions) > 100
    assert float(world.distance(positions).min()) >= 0.5
