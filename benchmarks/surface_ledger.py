"""The surface ledger's cost per frame, against GatherFrame's own work on the same frame (the P_c filter).

GatherFrame filters each frame into P_c (the baseline, timed in the same run), then, for the ledger,
filters it again to ``seen_range`` (3 m, 0.1 m voxels, every 3rd pixel) and adds both to the ledger.
Frames: the D455's 848x480, ray-cast by the scripted backend, an inspection view (a wall 1 m ahead) and
an exploration view (a wall 2.5 m ahead, the ground out to 3 m). Then the look-back's planning, once a
structure is done, after 120 frames round a 4 m block. Prints one JSON object per figure.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from safety_map import median_ms  # the map benchmark's timing: a sibling script, on the path when run

from flie_bt.perception.cloud import FilterParams, filter_frame
from flie_bt.perception.surfaces import SurfaceLedger
from flie_bt.planning.look_back import look_back_views
from flie_bt.testing import box, scripted_backend

FRAMES = 120
SEEN = FilterParams(max_range=3.0, lateral_limit=3.0, voxel_size=0.1, stride=3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    cpu0 = time.process_time()
    results = []
    views = {
        "inspection": [box(center=(1.3, 0.0, 1.0), size=(0.6, 3.0, 2.0))],
        "exploration": [box(center=(2.8, 0.0, 1.0), size=(0.6, 6.0, 2.0))],
    }
    for name, boxes in views.items():
        frame = scripted_backend(boxes, start=(0, 0, 1), flying=True, resolution=(848, 480)).frame()
        ledger = SurfaceLedger()

        def p_c(f=frame):
            return filter_frame(f.depth, f.intrinsics, f.T_world_optical, FilterParams())

        def account(f=frame, ledger=ledger):
            seen = filter_frame(f.depth, f.intrinsics, f.T_world_optical, SEEN)
            ledger.add_frame(f.T_world_optical[:3, 3], seen, p_c())

        base_ms, ledger_ms = median_ms(p_c, args.repeat), median_ms(account, args.repeat)
        results.append(
            {
                "figure": f"ledger, {name} frame",
                "p_c_filter_ms": round(base_ms, 3),
                "ledger_ms": round(ledger_ms - base_ms, 3),
                "ratio": round((ledger_ms - base_ms) / base_ms, 2),
            }
        )

    # Look-back planning after a loop of FRAMES frames round a 4 x 4 x 2 m block, seen to 3 m, of which
    # P_c (1.5 m) took in every face but one.
    block = box(center=(0.0, 0.0, 1.0), size=(4.0, 4.0, 2.0))
    ledger = SurfaceLedger()
    for k in range(FRAMES):
        angle = 2 * np.pi * k / FRAMES
        position = np.array([3.5 * np.sin(angle), -3.5 * np.cos(angle), 1.0])
        yaw = float(angle + np.pi / 2)
        camera = scripted_backend([block], start=position, start_yaw=yaw, flying=True, resolution=(848, 480))
        f = camera.frame()
        seen = filter_frame(f.depth, f.intrinsics, f.T_world_optical, SEEN)
        inspected = seen[seen[:, 0] < 1.9]  # the +x face never in P_c
        ledger.add_frame(position, seen, inspected)
    missed, facing = ledger.uninspected()
    everything = ledger.seen()
    ms = median_ms(lambda: look_back_views(missed, facing, everything, np.zeros(3)), max(3, args.repeat // 5))
    views_found = look_back_views(missed, facing, everything, np.zeros(3))
    results.append(
        {
            "figure": f"look-back planning after {FRAMES} frames",
            "ms": round(ms, 1),
            "missed_voxels": len(missed),
            "seen_voxels": len(everything),
            "views": len(views_found),
            "ledger_mb": round(ledger.nbytes / 2**20, 3),
        }
    )
    print(f"cpu {time.process_time() - cpu0:.1f} s, load average {os.getloadavg()}")
    for row in results:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
