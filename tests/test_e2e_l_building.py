"""End-to-end: the stock single-structure mission pointed at the L-shaped building of issue 13, in PyBullet.

The loop runs along wing B's inner face into the inner corner, where wing A stands across its path beside
the camera: without the seen-space layer the stock mission passes 0.35 m from wing A there (measured on
this world with ``safety: {seen_space: false}``); with it, the references into the corner are refused and
the vehicle keeps its clearance all the way. One flight for the module (the planner's own concave-corner
fix is not assumed: the test asks for no collision and the clearance, not for completion).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flie_bt.backends.pybullet.trace import MissionTrace
from flie_bt.cli import backend_config, make_backend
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


def test_the_layer_intervened_at_the_inner_corner_and_said_so(flight: dict) -> None:
    summary, info, tel = flight["summary"], flight["info"], flight["telemetry"]
    assert summary["safety_interventions"] >= 1
    lines = [m for m in info.get("messages", []) if m.startswith("safety t=")]
    assert len(lines) == summary["safety_interventions"]
    marks = [m for v in tel["safety"] for m in str(v).split(";") if m]
    assert len(marks) == summary["safety_interventions"]
    # The first intervention is about wing A's face at the inner corner (y = 0.3, x beyond 2.8).
    first = lines[0]
    where = first[first.index("obstacle at (") + len("obstacle at (") :].split(")")[0]
    x, y, _ = (float(v) for v in where.split(","))
    assert 2.8 <= x <= 5.2 and 0.3 <= y <= 0.5, first


def test_the_vehicle_kept_off_every_block_all_the_way(flight: dict) -> None:
    world = flight["world"]
    positions = np.array(flight["trace"].true_position)
    assert len(positions) > 100
    assert float(world.distance(positions).min()) >= 0.5
