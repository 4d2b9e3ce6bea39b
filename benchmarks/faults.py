"""The fault campaign (issue 7): the single-structure mission under each fault alone, over several seeds.

Each run is ``flie-bt run`` (``flie_bt.cli.main``) on a temporary copy of ``missions/single_structure.yaml``
(its world path made absolute, a ``faults:`` section added), headless (``--display none --no-plots``),
into a fresh run directory; the figures come from the run directory the CLI leaves: ``summary.json``
(outcome, coverage, standoff error, minimum clearance, collisions) and the telemetry's last row (landed:
the vehicle is on the ground at the end).

Targets (issue 7): with ``mocap_drift`` 0.1 m/min and ``depth_dropout`` 0.05 the mission completes in every
seed with coverage >= 0.85 and no collision; under every other fault the vehicle either completes or
holds and lands, with no collision (``safe``).

A mission takes 15-20 s wall here: the whole campaign (14 configurations) is ~4 min a seed on one core.
The CI subset is tests/test_fault_campaign.py.

Usage: python benchmarks/faults.py [--seeds 0,1] [--faults mocap_drift,camera_stall] [--jobs 2] [--keep DIR]
Prints one JSON line per run (``"run": ...``) as it finishes, then one JSON line per fault (``"fault": ...``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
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


def mission_text(faults: dict[str, Any], mission: Path = MISSION) -> str:
    """``mission``'s YAML with its world path absolute and ``faults`` as its ``faults:`` section."""
    lines = []
    for line in mission.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("world:"):
            indent = line[: len(line) - len(line.lstrip())]
            world = stripped.split(":", 1)[1].split("#", 1)[0].strip()
            line = f"{indent}world: {json.dumps(str((mission.parent / world).resolve()))}"
        lines.append(line)
    if faults:
        lines.append(f"faults: {json.dumps(faults)}")
    return "\n".join(lines) + "\n"


def run_one(
    name: str, seed: int, workdir: str | Path, faults: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Fly the mission once under ``FAULTS[name]`` (or ``faults``); the run's figures."""
    from flie_bt.cli import main
    from flie_bt.report.telemetry import read_telemetry

    section = FAULTS[name] if faults is None else faults
    work = Path(workdir) / f"{name}-seed{seed}"
    work.mkdir(parents=True, exist_ok=True)
    mission = work / "mission.yaml"
    mission.write_text(mission_text(section), encoding="utf-8")
    out = work / "run"
    args = ["run", str(mission), "--out", str(out), "--display", "none", "--no-plots", "--seed", str(seed)]
    wall0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
        code = main(args)
    wall = time.perf_counter() - wall0
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    landed = False
    with contextlib.suppress(Exception):
        tel = read_telemetry(out / "telemetry.csv")
        landed = bool(len(tel)) and float(tel["z"][-1]) < LANDED_Z
    events: dict[str, int] = {}
    with contextlib.suppress(Exception):
        for event in json.loads((out / "run.json").read_text()).get("fault_events", []):
            kind = str(event.get("fault", event.get("name", "?")))
            events[kind] = events.get(kind, 0) + 1
    outcome = str(summary.get("outcome", "error"))
    collisions = int(summary.get("collisions") or 0)
    return {
        "run": name,
        "seed": seed,
        "exit_code": code,
        "outcome": outcome,
        "complete": outcome == "complete",
        "landed": landed,
        "collisions": collisions,
        "safe": collisions == 0 and (outcome == "complete" or landed),
        "coverage": summary.get("coverage"),
        "standoff_error_mean_m": summary.get("standoff_error_mean_m"),
        "min_clearance_m": summary.get("min_clearance_m"),
        "sim_time_s": summary.get("sim_time_s"),
        "wall_time_s": round(wall, 1),
        "fault_events": events,
        "stderr_tail": err.getvalue().strip().splitlines()[-1:] if code not in (0, 1) else [],
    }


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
        jobs = [(n, s) for n in names for s in seeds]
        results: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = [pool.submit(run_one, n, s, workdir) for n, s in jobs]
            for future in futures:
                run = future.result()
                results[run["run"]].append(run)
                print(json.dumps(run), flush=True)
        ok = True
        for name in names:
            line = aggregate(name, sorted(results[name], key=lambda r: r["seed"]))
            ok = ok and line["target_met"]
            print(json.dumps(line), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
