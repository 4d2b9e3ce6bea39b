"""What recording run.mcap costs a mission: wall time with the MCAP sink against without, same run.

Flies ``missions/single_structure.yaml`` headless twice in one process, as ``flie-bt run`` records it
(BlackboardRecorder: telemetry.csv, clouds, the report at the end, no plots): once without subscribers
(the baseline), once with :class:`~flie_bt.report.mcap_sink.McapSink` writing run.mcap. Two figures:

- ``recording_share``: the wall time spent publishing mission events (every call into
  :class:`~flie_bt.run_events.RunEvents`: building the events, the tree snapshots, encoding, JPEG,
  writing and flushing the MCAP) over the wall time of the mission that recorded — the cost itself,
  timed around the calls, so other processes' load does not blur it;
- ``ratio``: the wall time of the whole mission with the sink over the baseline's (≤ 1.05 is the
  issue's budget); on a shared machine this one carries the load's noise.

Usage: python benchmarks/recording.py [--mission missions/single_structure.yaml] [--live]
The last line is one JSON object.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from flie_bt.mission_run import backend_config, make_backend  # noqa: E402
from flie_bt.report.mcap_sink import MCAP_FILE, McapSink  # noqa: E402
from flie_bt.run_record import BlackboardRecorder  # noqa: E402
from flie_bt.runner import run_mission  # noqa: E402
from flie_bt.trees import load_mission  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BUDGET = 1.05


def fly(mission_path: Path, out: Path, sink: bool, live: bool) -> dict[str, Any]:
    """One mission; its wall time, the time spent in the event calls, the MCAP's size."""
    mission = load_mission(mission_path)
    backend = make_backend(backend_config(mission))
    subscribers = [McapSink(out / MCAP_FILE, live_port=0 if live else None)] if sink else []
    recorder = BlackboardRecorder(out, {"mission": str(mission_path)}, plots=False, subscribers=subscribers)
    spent = [0.0]
    for name in ("start", "tick", "frame", "message", "end"):
        original = getattr(recorder.events, name)

        def timed(*args: Any, _fn: Any = original, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return _fn(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0

        setattr(recorder.events, name, timed)
    try:
        wall0 = time.perf_counter()
        result = run_mission(mission, backend, display="none", recorder=recorder)
        wall = time.perf_counter() - wall0
        sim = backend.time()
    finally:
        backend.close()
    size = (out / MCAP_FILE).stat().st_size if sink else 0
    counts = subscribers[0].counts if sink else {}
    return {"outcome": result.outcome, "sim_s": sim, "wall_s": wall, "events_s": spent[0], "mcap_bytes": size,
            "messages": sum(counts.values()), "frames": counts.get("/flie/camera/rgb", 0)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "single_structure.yaml"))
    parser.add_argument("--live", action="store_true", help="also serve the channels (no client connected)")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = fly(Path(args.mission), Path(tmp) / "base", sink=False, live=False)
        rec = fly(Path(args.mission), Path(tmp) / "mcap", sink=True, live=args.live)
    load_after = os.getloadavg()[0]
    share = rec["events_s"] / rec["wall_s"]
    ratio = rec["wall_s"] / base["wall_s"]
    print(f"load average (1 min) before {load_before:.2f}, after {load_after:.2f} on {os.cpu_count()} cores")
    for name, r in (("without sink", base), ("with McapSink", rec)):
        print(
            f"{name:14s}: {r['outcome']}, {r['sim_s']:.1f} s simulated in {r['wall_s']:.1f} s wall; "
            f"event calls {r['events_s']:.2f} s"
        )
    print(
        f"run.mcap {rec['mcap_bytes'] / 1e6:.1f} MB, {rec['messages']} messages, "
        f"{rec['frames']} camera frames; recording {100 * share:.2f} % of the mission's wall time; "
        f"wall ratio {ratio:.3f} (budget {BUDGET})"
    )
    figure = {
        "name": f"recording_{Path(args.mission).stem}",
        "recording_share": round(share, 4),
        "value": round(rec["wall_s"], 2),
        "baseline_value": round(base["wall_s"], 2),
        "baseline": "BlackboardRecorder without subscribers",
        "ratio": round(ratio, 4),
        "target_ratio": BUDGET,
        "events_s": round(rec["events_s"], 3),
        "mcap_mb": round(rec["mcap_bytes"] / 1e6, 2),
        "messages": rec["messages"],
        "frames": rec["frames"],
        "sim_s": round(rec["sim_s"], 2),
        "outcomes": [base["outcome"], rec["outcome"]],
        "live": bool(args.live),
        "loadavg": round(max(load_before, load_after), 2),
    }
    print(json.dumps(figure))


if __name__ == "__main__":
    main()
