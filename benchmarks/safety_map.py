"""The seen-space map's cost: insert an 848x480 frame, query a segment's clearance, memory of a big mission.

Baseline, timed in the same run: OctoMap (``pyoctomap``, ``pip install -e ".[bench]"``) — its C++
``insertPointCloud`` with free-space ray casting, fed the same endpoints as the NumPy map (every 6th
pixel), and a clearance query done the only way its Python API allows, one ``search`` per voxel of the
tube round the segment. Without pyoctomap the NumPy figures are printed alone.

Frames are ray-cast by the scripted backend at the D455's 848x480 and 86x57 deg: an inspection view (a
textured wall 1 m ahead, ground below) and an exploration view (a wall 5 m away, the ground out to 6 m).
Prints one JSON object per figure on its last lines: ms per call (median of ``--repeat``) and ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from flie_bt.perception.seen_space import SeenSpaceMap
from flie_bt.planning.routes import clearance_of
from flie_bt.testing import box, scripted_backend


def frames() -> dict[str, object]:
    views = {
        "inspection": [box(center=(1.3, 0.0, 1.0), size=(0.6, 3.0, 2.0))],  # face 1.0 m ahead
        "exploration": [box(center=(5.3, 0.0, 1.0), size=(0.6, 6.0, 2.0))],  # face 5.0 m ahead
    }
    out = {}
    for name, boxes in views.items():
        backend = scripted_backend(boxes, start=(0, 0, 1), flying=True, resolution=(848, 480), max_depth=6.0)
        out[name] = backend.frame()
    return out


def median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def endpoints(frame, stride: int) -> np.ndarray:
    """The world points of every ``stride``-th valid pixel (what both maps are fed)."""
    k = frame.intrinsics
    z = frame.depth[::stride, ::stride].astype(float)
    v, u = np.mgrid[0 : k.height : stride, 0 : k.width : stride]
    ok = (z >= 0.4) & (z <= 6.0)
    cam = np.stack([(u[ok] - k.cx) / k.fx * z[ok], (v[ok] - k.cy) / k.fy * z[ok], z[ok]], axis=1)
    t = frame.T_world_optical
    return cam @ t[:3, :3].T + t[:3, 3]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    try:
        import pyoctomap
    except ImportError:
        pyoctomap = None
    cpu0 = time.process_time()
    results = []
    for name, frame in frames().items():
        seen = SeenSpaceMap()
        ms = median_ms(
            lambda f=frame, s=seen: s.insert_depth(f.depth, f.intrinsics, f.T_world_optical), args.repeat
        )
        hits, free = seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
        row = {"figure": f"insert {name} frame", "numpy_ms": round(ms, 3), "hits": hits, "free_samples": free}
        if pyoctomap is not None:
            points = endpoints(frame, seen.params.stride)
            origin = frame.T_world_optical[:3, 3].astype(float)

            def octo(p=points, o=origin):
                tree = pyoctomap.OcTree(0.1)
                tree.insertPointCloud(p, o, max_range=6.0)

            octo_ms = median_ms(octo, max(3, args.repeat // 3))
            row.update(octomap_ms=round(octo_ms, 3), octomap_points=len(points), ratio=round(octo_ms / ms, 2))
        results.append(row)

    # Segment query: a 3 m pass along the inspection wall 0.4 m from it (its voxels inside the reach).
    frame = frames()["inspection"]
    seen = SeenSpaceMap()
    seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
    a, b = np.array([0.6, -1.5, 1.0]), np.array([0.6, 1.5, 1.0])
    ms = median_ms(lambda: clearance_of(seen, [a, b], 0.5), args.repeat * 10)
    clear, _ = clearance_of(seen, [a, b], 0.5)
    row = {"figure": "segment query (3 m, 0.5 m reach)", "numpy_ms": round(ms, 4), "clearance_m": clear}
    if pyoctomap is not None:
        tree = pyoctomap.OcTree(0.1)
        tree.insertPointCloud(endpoints(frame, 6), frame.T_world_optical[:3, 3].astype(float), max_range=6.0)
        res = 0.1
        axes = [np.arange(0.0, 1.2, res), np.arange(-2.1, 2.1, res), np.arange(0.4, 1.6, res)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3) + res / 2
        t = np.clip((grid - a) @ (b - a) / float((b - a) @ (b - a)), 0, 1)
        tube = grid[np.linalg.norm(grid - (a + t[:, None] * (b - a)), axis=1) <= 0.6]

        def octo_query():
            for p in tube:
                node = tree.search(p)
                if node is not None and tree.isNodeOccupied(node):
                    return False
            return True

        octo_ms = median_ms(octo_query, 10)
        row.update(octomap_ms=round(octo_ms, 3), tube_voxels=len(tube), ratio=round(octo_ms / ms, 1))
    results.append(row)

    # Memory: every chunk of a 50 x 50 x 10 m mission seen to 6 m on every side.
    seen = SeenSpaceMap()
    axes = [np.arange(-6.0, 56.0, 1.6), np.arange(-6.0, 56.0, 1.6), np.arange(0.3, 16.0, 1.6)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3) + 0.05
    for z in axes[2]:
        layer = grid[np.abs(grid[:, 2] - (z + 0.05)) < 1e-9]
        seen.insert_points(np.array([25.0, 25.0, z + 0.05]), layer)
    results.append(
        {
            "figure": "memory, 50 x 50 x 10 m mission (62 x 62 x 16 m seen)",
            "chunks": seen.chunks,
            "mb": round(seen.nbytes / 2**20, 1),
            "bound_mb": seen.params.max_memory_mb,
            "ratio_to_bound": round(seen.nbytes / 2**20 / seen.params.max_memory_mb, 3),
        }
    )
    print(f"cpu {time.process_time() - cpu0:.1f} s, load average {os.getloadavg()}")
    for row in results:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
