"""The shape's volume error over recorded runs, recomputed offline: judge a shape change without flying.

Each run directory given (or found below a directory given: any folder holding ``cloud.ply``,
``truth.npz`` and ``run.json``) is rebuilt as :func:`~flie_bt.report.summary.rebuild_summary` builds its
shape — the run's own report parameters, its merged cloud, its truth — and its volume error printed next
to the one its summary.json recorded. The figures: the median, quartiles and largest of |volume error|
over the runs, recomputed and as recorded. A campaign's runs (``benchmarks/worlds.py --out DIR``) are the
intended input: every generated family at once, not one world.

Usage: python benchmarks/shape_volume.py DIR [DIR ...]
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from flie_bt.report.ply import read_ply
from flie_bt.report.shape import alpha_shape
from flie_bt.report.summary import CLOUD, RUN_INFO, SUMMARY, TRUTH, ReportParams, read_run_info
from flie_bt.report.truth import load_truth


def run_dirs(roots: list[Path]) -> list[Path]:
    """The run directories at or below ``roots`` that hold a cloud, a truth and a run.json (sorted)."""
    found = set()
    for root in roots:
        for info in [root / RUN_INFO, *root.rglob(RUN_INFO)]:
            run = info.parent
            if info.exists() and (run / CLOUD).exists() and (run / TRUTH).exists():
                found.add(run)
    return sorted(found)


def volume_error(run: Path) -> dict[str, Any]:
    """The run's volume error recomputed with the current shape, and the one its summary recorded."""
    params = ReportParams.from_dict(read_run_info(run).get("report_params", {}))
    truth = sum(s.volume for s in load_truth(run / TRUTH))
    volume = alpha_shape(read_ply(run / CLOUD).vertices, params.shape).volume
    recorded = None
    if (run / SUMMARY).exists():
        recorded = json.loads((run / SUMMARY).read_text(encoding="utf-8")).get("volume_error")
    return {
        "run": str(run),
        "volume_m3": volume,
        "truth_m3": truth,
        "error": volume / truth - 1.0 if truth > 0 else math.nan,
        "recorded": recorded,
    }


def spread(errors: list[float]) -> dict[str, float]:
    a = np.abs(np.asarray([e for e in errors if e is not None and math.isfinite(e)], dtype=float))
    if not len(a):
        return {}
    q25, q50, q75 = np.percentile(a, [25, 50, 75])
    return {"median": float(q50), "q25": float(q25), "q75": float(q75), "max": float(a.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    args = ap.parse_args()
    rows = [volume_error(run) for run in run_dirs(args.dirs)]
    for r in rows:
        rec = "-" if r["recorded"] is None else f"{r['recorded']:+.4f}"
        vol = f"{r['volume_m3']:.3f} / {r['truth_m3']:.3f} m³"
        print(f"{r['error']:+.4f}  (recorded {rec})  {vol}  {r['run']}")
    result = {
        "runs": len(rows),
        "abs_error": spread([r["error"] for r in rows]),
        "abs_error_recorded": spread([r["recorded"] for r in rows]),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
