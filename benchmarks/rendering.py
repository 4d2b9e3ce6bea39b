"""Per-frame cost of the simulated D455 at 848x480 in PyBullet: the paths a frame can take, in one run.

- ``raster_rgbd``: TinyRenderer's one pass for depth and RGB, then the depth conversion and the noise
  model: what every frame cost before issue 15, and still costs with ``depth_source: raster``;
- ``raster_depth``: the same pass for a frame without RGB (``rgb: false``, ``depth_source: raster``);
- ``geometry_depth``: the depth ray-cast from the world's boxes (``BoxDepth``, ``depth_source:
  geometry``, the default), then the same noise model: what a frame costs at capture, and all it costs
  when its RGB is never read;
- ``raster_rgb``: the RGB pass alone (``D455Camera.colour``), what a deferred frame's RGB costs on its
  first read (scene recognition's frames: 21 of single_structure's 119).

The camera circles each world's first structure (standoff 1 m from its widest half, two heights, a
slight pitch), as an inspection does; every round runs the three paths one after the other on the same
pose, so load from other processes hits all alike. CPU time (``process_time``) is reported besides the
wall time: TinyRenderer and numpy are single-threaded here, so it is the one-core figure. The script
also prints how far the ray-cast depth is from the rasteriser's (no noise): the median and 99th
percentile of |dz| over pixels valid in either, and the share differing by more than 1 mm (pixel
centres either side of a silhouette).

Usage: python benchmarks/rendering.py [--rounds 3] [--worlds single_structure,multi_structure]
The last lines are one JSON object per figure: {"name", "path", "median_ms", "baseline",
"baseline_median_ms", "ratio"}; ``unread_rgb_frame`` is a frame whose RGB is never read (the deferred
path's capture) against the one-pass frame, ``deferred_rgb`` the RGB pass on a read against the same.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from flie_bt.backends.pybullet.camera import BoxDepth, CameraParams, D455Camera  # noqa: E402
from flie_bt.backends.pybullet.scene import build_scene, scene_boxes  # noqa: E402
from flie_bt.backends.pybullet.world import World, load_world  # noqa: E402
from flie_bt.perception.camera import optical_pose, rotation_rpy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def ring(world: World, n: int = 8) -> list[np.ndarray]:
    """Camera poses round the first structure at 1 m beyond its widest half, looking at its centre.

    Poses nearer than 0.5 m to any structure (the mission's clearance) are left out: a face at the
    near plane is where the rasteriser and the ray-cast may disagree, and no flight goes there.
    """
    lo, hi = world.structures[0].bounds
    centre = (lo + hi) / 2.0
    radius = 1.0 + float(np.max(hi[:2] - lo[:2])) / 2.0
    poses = []
    for i, yaw in enumerate(np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)):
        position = centre + radius * np.array([math.cos(yaw), math.sin(yaw), 0.0])
        position[2] = (0.6, 1.2)[i % 2]
        if world.distance(position[None])[0] >= 0.5:  # not inside or against another structure
            poses.append(optical_pose(position, rotation_rpy(0.0, 0.1 * (i % 2), yaw + math.pi)))
    return poses


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall ms, CPU ms) of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return 1e3 * (time.perf_counter() - w0), 1e3 * (time.process_time() - c0)


def bench_world(name: str, rounds: int) -> dict[str, object]:
    """The three paths on one world: per-frame times and the depth agreement."""
    world = load_world(ROOT / "missions" / "worlds" / f"{name}.yaml")
    client = p.connect(p.DIRECT)
    try:
        with tempfile.TemporaryDirectory() as textures:
            build_scene(client, world, Path(textures))
            prm = CameraParams()
            geometry = BoxDepth(dataclasses.replace(prm, rgb=False), *scene_boxes(world))
            paths: dict[str, Callable[[np.ndarray], object]] = {
                "raster_rgbd": D455Camera(client, prm).render,
                "raster_depth": D455Camera(client, dataclasses.replace(prm, rgb=False)).render,
                "geometry_depth": D455Camera(client, prm, geometry=geometry).depth,
                "raster_rgb": D455Camera(client, prm).colour,
            }
            poses = ring(world)
            for path in paths.values():
                path(poses[0])  # warm-up
            times: dict[str, list[tuple[float, float]]] = {k: [] for k in paths}
            for _ in range(rounds):
                for pose in poses:
                    for key, path in paths.items():
                        times[key].append(timed(lambda path=path, pose=pose: path(pose)))
            exact = D455Camera(client, dataclasses.replace(prm, noise=0.0, rgb=False))
            errors = []
            for pose in poses:
                truth = exact.render(pose)[0]
                cast = exact.corrupt(geometry.depth(pose))
                valid = (truth > 0) | (cast > 0)
                errors.append(np.abs(truth - cast)[valid])
    finally:
        p.disconnect(physicsClientId=client)
    err = np.concatenate(errors)
    return {
        "world": name,
        "wall_ms": {k: float(np.median([t[0] for t in v])) for k, v in times.items()},
        "cpu_ms": {k: float(np.median([t[1] for t in v])) for k, v in times.items()},
        "frames": len(poses) * rounds,
        "dz_median_m": float(np.median(err)),
        "dz_p99_m": float(np.quantile(err, 0.99)),
        "dz_over_1mm": float(np.mean(err > 1e-3)),
    }


def main() -> None:
    """Time the paths per world; a table, then one JSON line per figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--worlds", default="single_structure,multi_structure")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    results = [bench_world(w, args.rounds) for w in args.worlds.split(",")]
    print(f"load average (1 min) {load:.2f} on {os.cpu_count()} cores; medians per frame, 848x480")
    for r in results:
        cells = "\n  ".join(
            f"{k:15s} {r['wall_ms'][k]:6.1f} ms wall {r['cpu_ms'][k]:6.1f} ms cpu" for k in r["cpu_ms"]
        )
        print(
            f"{r['world']}:\n  {cells}\n  ray-cast vs rasterised depth: median {r['dz_median_m']:.1e} m, "
            f"p99 {r['dz_p99_m']:.1e} m, {100 * r['dz_over_1mm']:.2f} % of valid pixels > 1 mm (edges)"
        )
    for r in results:
        pairs = (  # (figure name, path, baseline)
            ("unread_rgb_frame", "geometry_depth", "raster_rgbd"),  # a frame whose RGB is never read
            ("deferred_rgb", "raster_rgb", "raster_rgbd"),  # its RGB pass, when read, vs the one-pass frame
            ("geometry_depth", "geometry_depth", "raster_depth"),
            ("raster_depth", "raster_depth", "raster_rgbd"),
        )
        for label, key, base in pairs:
            figure = {
                "name": f"render_{label}_{r['world']}",
                "path": key,
                "median_ms": round(r["cpu_ms"][key], 2),
                "baseline": base,
                "baseline_median_ms": round(r["cpu_ms"][base], 2),
                "ratio": round(r["cpu_ms"][base] / r["cpu_ms"][key], 3),
                "wall_median_ms": round(r["wall_ms"][key], 2),
                "baseline_wall_median_ms": round(r["wall_ms"][base], 2),
                "frames": r["frames"],
                "loadavg": round(load, 2),
            }
            print(json.dumps(figure))


if __name__ == "__main__":
    main()
