"""Wall-time cost of the simulation's two hot paths: one camera frame, and one 0.05 s control step
(12 physics steps with the flight controller, plus one NMPC solve and the yaw loop).
Wall times suffer when other processes share the cores; the ``cpu_*`` fields (process CPU time, all
threads) do not, and for the single-threaded TinyRenderer they are what the wall time would be alone.

``python -m flie_bt.backends.pybullet.timing [--renderer tiny|egl] [--physics numpy|pybullet]
[--frames 10] [--steps 200]`` prints
JSON lines (one per measurement) for the benchmarks; the vehicle hovers 1 m from the single-structure
world's near face, as it does while inspecting, and follows a slowly moving reference.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from flie_bt.backends.pybullet import make_backend
from flie_bt.platform import Reference

WORLD = Path(__file__).resolve().parents[3] / "missions" / "worlds" / "single_structure.yaml"


def measure(
    renderer: str = "tiny", frames: int = 10, steps: int = 200, seed: int = 0, physics: str = "numpy"
) -> list[dict]:
    """Median/p90 render cost per frame and wall cost per control step (with its physics/NMPC split)."""
    config = {"world": str(WORLD), "renderer": renderer, "physics": physics}
    backend = make_backend(config, WORLD.parent, seed)
    try:
        backend.arm()
        backend.takeoff(0.9)
        for _ in range(120):
            backend.advance(0.05)
        face = Reference(np.array([1.08, 0.0, 0.9]), 0.0)  # camera 1.0 m from the face at x = 2.2
        backend.set_reference(face)
        for _ in range(200):
            backend.advance(0.05)
        stats = backend.stats
        render, render_cpu = [], []
        for _ in range(frames):
            backend.advance(0.05)
            t0, c0 = time.perf_counter(), time.process_time()
            frame = backend.frame()
            render.append(time.perf_counter() - t0)
            render_cpu.append(time.process_time() - c0)
        physics0, nmpc0, solves0 = stats.physics_time_s, stats.nmpc_time_s, len(stats.nmpc_solve_times)
        wall = []
        cpu0 = time.process_time()
        for k in range(steps):
            offset = np.array([0.0, 0.3 * math.sin(0.05 * k), 0.0])
            backend.set_reference(Reference(face.position + offset, 0.0))
            t0 = time.perf_counter()
            backend.advance(0.05)
            wall.append(time.perf_counter() - t0)
        step_cpu = (time.process_time() - cpu0) / steps
        solves = np.array(stats.nmpc_solve_times[solves0:])
        h, w = frame.depth.shape
        return [
            {
                "name": "pybullet.render_frame",
                "renderer": backend.renderer,
                "resolution": f"{w}x{h}",
                "valid_fraction": round(float(np.mean(frame.depth > 0)), 3),
                "median_ms": round(1e3 * float(np.median(render)), 2),
                "p90_ms": round(1e3 * float(np.percentile(render, 90)), 2),
                "cpu_median_ms": round(1e3 * float(np.median(render_cpu)), 2),  # all threads
                "n": frames,
            },
            {
                "name": "pybullet.control_step",
                "period_s": 0.05,
                "physics": physics,
                "physics_steps": backend._steps_per_control,
                "median_ms": round(1e3 * float(np.median(wall)), 3),
                "mean_ms": round(1e3 * float(np.mean(wall)), 3),
                "cpu_mean_ms": round(1e3 * step_cpu, 3),
                "physics_mean_ms": round(1e3 * (stats.physics_time_s - physics0) / steps, 3),
                "nmpc_mean_ms": round(1e3 * (stats.nmpc_time_s - nmpc0) / steps, 3),
                "nmpc_solve_median_ms": round(1e3 * float(np.median(solves)), 3),
                "nmpc_solve_p99_ms": round(1e3 * float(np.percentile(solves, 99)), 3),
                "real_time_factor_without_frames": round(0.05 / float(np.mean(wall)), 1),
                "n": steps,
            },
        ]
    finally:
        backend.close()


def main(argv: list[str] | None = None) -> None:
    """Print the measurements as JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    parser.add_argument("--physics", choices=("numpy", "pybullet"), default="numpy")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    for row in measure(args.renderer, args.frames, args.steps, args.seed, args.physics):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
