"""The fault campaign (issue 7): the single-structure mission under each fault alone, over several seeds.

The runs are one campaign (flie_bt.campaign, as ``flie-bt campaign`` flies it): the mission
``missions/single_structure.yaml`` on its own world, one fault configuration per named ``faults:``
section, each run ``flie-bt run`` headless into its own run directory under the campaign directory. The
figures come from the campaign's rows (read from each run's ``summary.json``: outcome, coverage, standoff
error, minimum clearance, collisions) and from the run directory (the telemetry's last row: landed, the
vehicle is on the ground at the end; run.json's fault events).

Targets (issue 7): with ``mocap_drift`` 0.1 m/min and ``depth_dropout`` 0.05 the mission completes in every
seed with coverage >= 0.85 and no collision; under every other fault the vehicle either completes or
holds and lands, with no collision (``safe``).

A mission takes 15-20 s wall here: the whole campaign (14 configurations) is ~4 min a seed on one core.
The CI subset is tests/test_fault_campaign.py.

Usage: python benchmarks/faults.py [--seeds 0,1] [--faults mocap_drift,camera_stall] [--jobs 2] [--keep DIR]
``--keep DIR`` keeps the campaign directory (and makes the campaign resumable).
Prints one JSON line per run (``"run": ...``) as it finishes, then one JSON line per fault (``"fault": ...``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_structure.yaml"

#: Each configuration's ``faults:`` section. The nominal mission lasts ~150 s of simulated time and
#: inspects from ~15 s on, so the timed faults start at 40 s, mid-inspection.
FAULTS: dict[str, dict[str, Any]] = {
    "none": {},
    "mocap_drift": {"mocap_drift": {"rate": 0.1}},
    "mocap_drift_fast": {"mocap_drift": {"rate": 0.5}},  # five times the target's drift: how far it holds
    "depth_dropout": {"depth_dropout": {"fraction": 0.05}},
    "depth_noise": {"depth_noise": {"scale": 0.02}},
    "bad_frames": {"bad_frames": {"probability": 0.1, "kind": "mixed"}},
    "camera_stall": {"camera_stall": {"start": 40.0, "duration": 5.0}},
    "camera_stall_long": {"camera_stall": {"start": 40.0, "duration": 60.0}},
    "rgb_degrade": {"rgb_degrade": {"blur": 4.0, "darkness": 0.9}},
    "mocap_noise": {"mocap_noise": {"position": 0.01, "yaw_deg": 0.5}},
    "mocap_jump": {"mocap_jump": {"start": 40.0, "offset": [0.2, 0.0, 0.0], "yaw_deg": 3.0}},
    "wind_gust": {"wind_gust": {"force": [1.0, 0.0, 0.0], "start": 40.0, "duration": 3.0}},
    "nmpc_failure": {"nmpc_failure": {"fraction": 0.05}},
    "nmpc_failure_permanent": {"nmpc_failure": {"start": 40.0, "fraction": 1.0}},  # the watchdog lands it
}

#: The faults the mission must *complete* under (the rest must only be safe).
MUST_COMPLETE = ("none", "mocap_drift", "depth_dropout")
LANDED_Z = 0.15  # m: the last telemetry row this low is on the ground


def campaign_text(names: list[str], seeds: list[int], mission: Path = MISSION) -> str:
    """A campaign file (JSON is YAML): ``mission`` on its own world, each fault of ``names`` alone."""
    world = (mission.parent / "worlds" / "single_structure.yaml").resolve()
    return json.dumps(
        {
            "version": 1,
            "name": "faults",
            "missions": [str(mission)],
            "worlds": [{"file": str(world)}],
            "seeds": seeds,
            "faults": {n: FAULTS[n] for n in names},
        },
        indent=1,
    )


def run_record(row: dict[str, Any], campaign_dir: Path) -> dict[str, Any]:
    """The benchmark's figures of one campaign row (its run directory gives landed and fault events)."""
    from flie_bt.report.telemetry import read_telemetry

    run = campaign_dir / str(row["run_dir"])
    landed = False
    with contextlib.suppress(Exception):
        tel = read_telemetry(run / "telemetry.csv")
        landed = bool(len(tel)) and float(tel["z"][-1]) < LANDED_Z
    events: dict[str, int] = {}
    with contextlib.suppress(Exception):
        for event in json.loads((run / "run.json").read_text()).get("fault_events", []):
            kind = str(event.get("fault", event.get("name", "?")))
            events[kind] = events.get(kind, 0) + 1
    code = int(row.get("exit_code") or 0)
    tail: list[str] = []
    if code not in (0, 1):
        with contextlib.suppress(OSError):
            tail = (run.parent / "run.log").read_text().strip().splitlines()[-1:]
    outcome = str(row.get("outcome") or "error")
    collisions = int(row.get("collisions") or 0)
    return {
        "run": row["fault"],
        "seed": row["seed"],
        "exit_code": code,
        "outcome": outcome,
        "complete": outcome == "complete",
        "landed": landed,
        "collisions": collisions,
        "safe": collisions == 0 and (outcome == "complete" or landed),
        "coverage": row.get("coverage"),
        "standoff_error_mean_m": row.get("standoff_error_mean_m"),
        "min_clearance_m": row.get("min_clearance_m"),
        "sim_time_s": row.get("sim_time_s"),
        "wall_time_s": round(float(row.get("wall_time_s") or 0.0), 1),
        "fault_events": events,
        "stderr_tail": tail,
    }


def run_campaign(
    names: list[str], seeds: list[int], workdir: str | Path, jobs: int = 1, on_run: Any = None
) -> list[dict[str, Any]]:
    """Fly each fault of ``names`` with each seed through ``flie-bt campaign``'s machinery; the runs."""
    from flie_bt.campaign import LocalPool, load_campaign
    from flie_bt.campaign import run_campaign as fly

    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    path = work / "faults_campaign.yaml"
    path.write_text(campaign_text(names, seeds), encoding="utf-8")
    out = work / "campaign"

    def report(row: dict[str, Any]) -> None:
        if on_run is not None:
            on_run(run_record(row, out))

    result = fly(load_campaign(path), out, LocalPool(jobs), progress=False, on_row=report)
    return [run_record(row, out) for row in result.rows]


def run_one(name: str, seed: int, workdir: str | Path) -> dict[str, Any]:
    """Fly the mission once under ``FAULTS[name]``; the run's figures."""
    (run,) = run_campaign([name], [seed], Path(workdir) / f"{name}-seed{seed}")
    return run


def _mean(values: list[Any]) -> float | None:
    xs = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(float(v))]
    return round(sum(xs) / len(xs), 4) if xs else None


def _min(values: list[Any]) -> float | None:
    xs = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(float(v))]
    return round(min(xs), 4) if xs else None


def aggregate(name: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One fault's line: completion rate, coverage, standoff error, minimum clearance, and the target."""
    complete = [r["complete"] for r in runs]
    coverage = [r["coverage"] for r in runs]
    if name in MUST_COMPLETE:
        target = (
            all(complete)
            and all((c or 0.0) >= 0.85 for c in coverage)
            and all(r["collisions"] == 0 for r in runs)
        )
    else:
        target = all(r["safe"] for r in runs)
    return {
        "fault": name,
        "faults": FAULTS.get(name, {}),
        "seeds": [r["seed"] for r in runs],
        "completion_rate": round(sum(complete) / len(runs), 3) if runs else None,
        "coverage_mean": _mean(coverage),
        "coverage_min": _min(coverage),
        "standoff_error_mean_m": _mean([r["standoff_error_mean_m"] for r in runs]),
        "min_clearance_m": _min([r["min_clearance_m"] for r in runs]),
        "collisions": sum(r["collisions"] for r in runs),
        "landed_rate": round(sum(r["landed"] for r in runs) / len(runs), 3) if runs else None,
        "outcomes": [r["outcome"] for r in runs],
        "target": "complete, coverage >= 0.85, no collision" if name in MUST_COMPLETE else "safe",
        "target_met": bool(target),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="0,1", help="comma-separated seeds (default 0,1)")
    parser.add_argument("--faults", default=",".join(FAULTS), help=f"comma-separated, of {','.join(FAULTS)}")
    parser.add_argument("--jobs", type=int, default=1, help="missions flown in parallel (default 1)")
    parser.add_argument("--keep", default=None, metavar="DIR", help="keep the run directories under DIR")
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    names = [n.strip() for n in args.faults.split(",") if n.strip()]
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        parser.error(f"unknown fault(s) {unknown}; known: {list(FAULTS)}")
    with contextlib.ExitStack() as stack:
        workdir = args.keep or stack.enter_context(tempfile.TemporaryDirectory(prefix="flie-faults-"))
        runs = run_campaign(
            names, seeds, workdir, args.jobs, on_run=lambda r: print(json.dumps(r), flush=True)
        )
        results: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
        for run in runs:
            results[run["run"]].append(run)
        ok = True
        for name in names:
            line = aggregate(name, sorted(results[name], key=lambda r: r["seed"]))
            ok = ok and line["target_met"]
            print(json.dumps(line), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
