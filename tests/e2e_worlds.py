"""Fly the stock ``missions/single_structure.yaml`` on another world, as a new user would (issue 13).

``fly_on(world, out)`` loads the shipped mission, points its backend at ``world`` (a world file in the
same format) and flies it with the helpers of ``test_e2e_single_structure`` (the run directory's
recorder and the simulation's ground truth). ``base_loop_turn`` reads the run's telemetry: how far the
heading turned on the base loop before the first climb.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from test_e2e_single_structure import Both

from flie_bt.backends.pybullet.trace import MissionTrace
from flie_bt.mission_run import backend_config, make_backend
from flie_bt.run_record import BlackboardRecorder
from flie_bt.runner import run_mission
from flie_bt.trees import load_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_structure.yaml"
WORLDS = ROOT / "missions" / "worlds"


def fly_on(world: Path, out: Path) -> dict:
    """The stock mission flown on ``world``: result, trace, summary, failure, stats, run directory."""
    mission = load_mission(MISSION)
    mission.raw["backend"]["world"] = str(world)  # absolute: the backend resolves it as given
    mission.backend["world"] = str(world)
    backend = make_backend(backend_config(mission))
    recorder = BlackboardRecorder(out, {"mission": str(MISSION)}, plots=False)
    trace = MissionTrace()
    try:
        result = run_mission(mission, backend, display="none", recorder=Both(recorder, trace))
        failure, stats = backend.failure, backend.stats
    finally:
        backend.close()
    summary = json.loads((out / "summary.json").read_text())
    run = {"result": result, "trace": trace, "summary": summary, "failure": failure, "stats": stats}
    return {**run, "out": out}


def base_loop_turn(out: Path) -> float:
    """Degrees the commanded heading turned through while Inspect flew the base loop (telemetry loop 1)."""
    turned, last = 0.0, None
    with (out / "telemetry.csv").open() as f:
        for row in csv.DictReader(f):
            if "Inspect" not in row["behaviour"] or row["loop"] != "1" or not row["cmd_yaw"]:
                continue
            yaw = float(row["cmd_yaw"])
            if last is not None:
                turned += math.remainder(yaw - last, 2.0 * math.pi)
            last = yaw
    return abs(math.degrees(turned))
