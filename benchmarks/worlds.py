"""The generalisation benchmark (issue 12): the stock missions over a fixed list of generated worlds.

Worlds (seeds fixed below): three single-structure worlds of each family, and eight mixed worlds of two
or three structures of any family. ``missions/single_structure.yaml`` flies the single-structure worlds
without a wall; ``missions/multi_structure.yaml`` (edge checks at breaches, E1 across gaps, several
structures) flies the rest. Both run through the campaign machinery (flie_bt.campaign: one campaign
per mission, the world's geofence, each run its own run directory), and every figure comes from the
runs' summary.json files.

Prints one JSON line per run as it finishes, one line per family (``"name": "generalisation_family"``;
a run counts for every family in its world), and last the aggregate::

    {"name": "generalisation", "worlds": N, "completion": ..., "collisions": ..., "min_clearance_m": ...,
     "coverage_median": ..., "coverage_min": ..., "volume_error_median": ..., "runs_per_hour": ...}

Usage: python benchmarks/worlds.py [--jobs N] [--out DIR] [--limit N] [--max-time S]
``--out`` keeps the campaign directories (and makes the benchmark resumable); ``--limit`` flies only the
first N worlds of the list (a subset, said so in the aggregate's ``subset`` field).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SINGLE = ROOT / "missions" / "single_structure.yaml"
MULTI = ROOT / "missions" / "multi_structure.yaml"

FAMILIES = ("block", "l_shape", "u_shape", "t_shape", "hall", "wall", "low", "tower")
#: (seed, families, structures), interleaved so that any first N worlds spread over the families: each
#: family once (seeds 100, 110, ... 170), four mixed worlds of two or three structures (900-903), each
#: family again (101, ...), four more mixed (904-907), each family a third time (102, ...).
_FAMILY_WORLDS = [[(100 + 10 * i + k, (family,), 1) for i, family in enumerate(FAMILIES)] for k in range(3)]
_MIXED_WORLDS = [(900 + k, (), 2 + k % 2) for k in range(8)]
WORLDS: tuple[tuple[int, tuple[str, ...], int], ...] = (
    *_FAMILY_WORLDS[0],
    *_MIXED_WORLDS[:4],
    *_FAMILY_WORLDS[1],
    *_MIXED_WORLDS[4:],
    *_FAMILY_WORLDS[2],
)


def mission_for(families: tuple[str, ...], structures: int) -> Path:
    """The stock mission for a world: multi_structure for several structures or a broken wall."""
    return MULTI if structures > 1 or "wall" in families else SINGLE


def campaign_text(
    name: str, mission: Path, worlds: list[tuple[int, tuple[str, ...], int]], max_time: float | None = None
) -> str:
    """A campaign file (JSON is YAML) flying ``mission`` on the generated ``worlds``; with ``max_time`` it
    replaces the mission's own time limit."""
    entries = [
        {"generate": {"seed": seed, "structures": n, **({"families": list(f)} if f else {})}}
        for seed, f, n in worlds
    ]
    return json.dumps(
        {
            "version": 1,
            "name": name,
            "missions": [str(mission)],
            "worlds": entries,
            "seeds": [0],
            **({"max_time": max_time} if max_time is not None else {}),
        },
        indent=1,
    )


def aggregate(rows: list[dict[str, Any]], flown: int, wall_s: float, subset: bool) -> dict[str, Any]:
    """The aggregate line; ``runs_per_hour`` counts the ``flown`` runs of this invocation (not those a
    resumed benchmark found finished)."""
    from flie_bt.campaign.report import stats

    s = stats(rows)
    line = {
        "name": "generalisation",
        "worlds": len(rows),
        "completion": s["completion"],
        "collisions": s["collisions"],
        "runs_with_collision": s["runs_with_collision"],
        "min_clearance_m": s["min_clearance_m"],
        "coverage_median": s["coverage_median"],
        "coverage_min": s["coverage_min"],
        "volume_error_median": s["volume_error_median"],
        "runs_per_hour": round(flown / (wall_s / 3600.0), 1) if wall_s > 0 and flown else None,
    }
    if subset:
        line["subset"] = f"{len(rows)} of {len(WORLDS)} worlds"
    return line


def main(argv: list[str] | None = None) -> int:
    from flie_bt.campaign import LocalPool, load_campaign, run_campaign
    from flie_bt.campaign.report import groups, stats

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=1, help="missions flown in parallel (default 1)")
    parser.add_argument("--out", default=None, metavar="DIR", help="keep the campaigns under DIR (resumable)")
    parser.add_argument("--limit", type=int, default=None, metavar="N", help="only the first N worlds")
    parser.add_argument(
        "--max-time",
        type=float,
        default=None,
        metavar="S",
        help="simulated s per run (default: each stock mission's own backend.max_time)",
    )
    args = parser.parse_args(argv)
    worlds = list(WORLDS[: args.limit] if args.limit else WORLDS)
    rows: list[dict[str, Any]] = []
    flown = 0
    wall0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        work = Path(args.out or stack.enter_context(tempfile.TemporaryDirectory(prefix="flie-worlds-")))
        work.mkdir(parents=True, exist_ok=True)
        for name, mission in (("worlds_single", SINGLE), ("worlds_multi", MULTI)):
            mine = [w for w in worlds if mission_for(w[1], w[2]) == mission]
            if not mine:
                continue
            path = work / f"{name}.yaml"
            path.write_text(campaign_text(name, mission, mine, args.max_time), encoding="utf-8")
            result = run_campaign(
                load_campaign(path),
                work / name,
                LocalPool(args.jobs),
                progress=False,
                on_row=lambda row: print(json.dumps(row), flush=True),
            )
            rows += result.rows
            flown += len(result.rows) - result.skipped
            if result.stopped:  # Ctrl-C: what finished is reported, the rest waits for the next invocation
                break
    wall = time.perf_counter() - wall0
    for family, sub in groups(rows).items():
        print(json.dumps({"name": "generalisation_family", "family": family, **stats(sub)}), flush=True)
    print(json.dumps(aggregate(rows, flown, wall, len(worlds) < len(WORLDS))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
