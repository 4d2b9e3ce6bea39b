"""A whole mission in PyBullet: real-time factor (simulated s per wall s) and where the wall time goes.

Runs ``missions/single_structure.yaml`` headless, as ``flie-bt run --display none`` does (same tree,
same backend, same seed), once per renderer, physics path and frame path asked for, and splits the
wall time with timers wrapped around the existing calls (no print or timer inside a hot path):

- ``physics``: the rigid body's steps (numpy integrator or PyBullet), the emulated flight controller
  and the contact check (the backend's own ``stats.physics_time_s``);
- ``nmpc``: the 20 Hz control step: pose source, set-point governor, NMPC solve, yaw loop
  (``stats.nmpc_time_s``);
- ``rendering``: ``PybulletBackend.frame`` (the D455's depth and noise, and the RGB of the frames that
  rasterise it; ``stats.render_time_s``, deferred RGB renders included);
- ``perception``: the cloud filter and nearest-point search called by GatherFrame, Inspect and the
  exploration policies;
- ``scene``: ORB scene recognition (SceneRecognizer.set_query / update);
- ``tree``: the rest of ``tree.tick()`` (py_trees, blackboard, the behaviours' own logic);
- ``other``: everything else: ``advance``'s own loop and the runner loop.

Wall times suffer when other processes share the cores; ``cpu_s`` (process CPU time) much less so.

No run directory is recorded (``flie-bt run`` also writes telemetry every tick and, at the end, the
cloud, shape and summary: the recorder's cost is not the simulation's).

Frame paths (``--paths``; issue 15):

- ``deferred``: the shipped default: the depth ray-cast from the world's boxes at capture, the RGB
  rasterised on its first read (``camera.depth_source: geometry``), and SceneRecog scoring only the
  frames whose score can change a decision (``score_frames: gated``), so few frames' RGB is ever read;
- ``eager``: the previous path: every frame rasterised for depth and RGB in one pass (``depth_source:
  raster``) and every frame scored (``score_frames: all``);
- ``eager_gated``: ``raster`` with ``gated``: what the scoring alone saves (every frame still rasterised).

Baselines, in the same run: for the real-time factor, the previous path (TinyRenderer, ``physics:
pybullet``, ``eager``) when it was flown, else the first run, and ``target_ratio`` against the issue's
20x real time; for physics (``physics: numpy``, the default), the same mission with ``physics:
pybullet`` (PyBullet steps the body every step), the ratio being how many times less wall time physics
takes; for frames, the same mission on the ``eager`` path, the ratio being how many times less wall time
rendering takes.

Usage: python benchmarks/mission.py [--renderers tiny,egl] [--physics numpy,pybullet]
       [--paths deferred,eager] [--mission missions/single_structure.yaml]
The last lines are one JSON object per figure.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import yaml  # noqa: E402

import flie_bt.behaviours.conditions as conditions_mod  # noqa: E402
import flie_bt.behaviours.explore as explore_mod  # noqa: E402
import flie_bt.behaviours.inspect as inspect_mod  # noqa: E402
import flie_bt.behaviours.sensing as sensing_mod  # noqa: E402
from flie_bt.mission_run import backend_config, make_backend  # noqa: E402
from flie_bt.perception.scene import SceneRecognizer  # noqa: E402
from flie_bt.runner import run_mission  # noqa: E402
from flie_bt.trees import load_mission_text  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET_RTF = 20.0
# frame path -> (camera.depth_source, SceneRecog's score_frames): see the module docstring
PATHS = {"deferred": ("geometry", "gated"), "eager": ("raster", "all"), "eager_gated": ("raster", "gated")}


class Timers:
    """Accumulated wall time per part, from wrappers around existing functions."""

    def __init__(self) -> None:
        self.total: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._depth: dict[str, int] = {}

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` timed into ``part`` (a call nested in a call of the same part is counted once)."""

        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._depth.get(part):
                return fn(*args, **kwargs)
            self._depth[part] = 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[part] = self.total.get(part, 0.0) + time.perf_counter() - t0
                self.calls[part] = self.calls.get(part, 0) + 1
                self._depth[part] = 0

        return timed


@contextlib.contextmanager
def patched(timers: Timers) -> Iterator[None]:
    """Time perception and scene recognition where the behaviours call them; restore afterwards."""
    saved: list[tuple[Any, str, Any]] = []

    def patch(owner: Any, name: str, part: str) -> None:
        original = getattr(owner, name)
        saved.append((owner, name, original))
        setattr(owner, name, timers.wrap(part, original))

    for module in (sensing_mod, explore_mod, inspect_mod, conditions_mod):
        for name in ("filter_frame", "nearest_point", "exclude_near"):
            if hasattr(module, name):
                patch(module, name, "perception")
    patch(SceneRecognizer, "set_query", "scene")
    patch(SceneRecognizer, "update", "scene")
    try:
        yield
    finally:
        for owner, name, original in reversed(saved):
            setattr(owner, name, original)


class TickTimer:
    """A recorder that only times ``tree.tick`` (no telemetry: the figure is the flight's own cost)."""

    def __init__(self, timers: Timers) -> None:
        self.timers = timers

    def start(self, mission: Any, backend: Any, tree: Any) -> None:
        """Wrap the tree's tick (an instance attribute: nothing global)."""
        tree.tick = self.timers.wrap("tick", tree.tick)

    def on_tick(self, tree: Any, backend: Any) -> None:
        """Nothing per tick."""

    def finish(self, outcome: str, interrupted: bool, messages: object = ()) -> None:
        """Nothing to save."""


def load_with_path(mission_path: Path, path: str) -> Any:
    """The mission with the frame path's camera ``depth_source`` and SceneRecog ``score_frames`` set."""
    depth_source, score_frames = PATHS[path]
    data = yaml.safe_load(mission_path.read_text())
    data.setdefault("camera", {})["depth_source"] = depth_source
    data.setdefault("parameters", {})["score_frames"] = score_frames
    return load_mission_text(yaml.safe_dump(data), file=mission_path.name, base_dir=mission_path.parent)


def run(mission_path: Path, renderer: str, physics: str, path: str, seed: int | None) -> dict[str, Any]:
    """Fly the mission once; the real-time factor and the wall-time breakdown."""
    mission = load_with_path(mission_path, path)
    config = backend_config(mission, seed=seed)
    config.raw["backend"]["renderer"] = renderer  # what the pybullet factory reads (the mission's section)
    config.raw["backend"]["physics"] = physics
    backend = make_backend(config)
    timers = Timers()
    try:
        with patched(timers):
            wall0, cpu0 = time.perf_counter(), time.process_time()
            result = run_mission(mission, backend, display="none", recorder=TickTimer(timers))
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        stats = backend.stats
        used = backend.renderer
        sim = backend.time()
    finally:
        backend.close()
    t = timers.total
    parts = {
        "physics": stats.physics_time_s,
        "nmpc": stats.nmpc_time_s,
        "rendering": stats.render_time_s,
        "perception": t.get("perception", 0.0),
        "scene": t.get("scene", 0.0),
    }
    tick = t.get("tick", 0.0)
    parts["tree"] = tick - parts["rendering"] - parts["perception"] - parts["scene"]
    # advance()'s own loop and the runner
    parts["other"] = wall - tick - stats.physics_time_s - stats.nmpc_time_s
    return {
        "renderer": used,
        "physics": physics,
        "path": path,
        "pybullet_steps": stats.pybullet_steps,
        "physics_steps": stats.physics_steps,
        "outcome": result.outcome,
        "sim_s": sim,
        "wall_s": wall,
        "rtf": sim / wall,
        "cpu_s": cpu,  # process CPU time, all threads: on a shared machine, what the wall time would be alone
        "frames": stats.frames,
        "rgb_frames": stats.rgb_frames,
        "ms_per_frame": 1e3 * stats.render_time_s / max(stats.frames, 1),
        "parts": parts,
    }


def main() -> None:
    """Run the mission per renderer, physics and frame path; print a table, then one JSON line a figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "single_structure.yaml"))
    parser.add_argument("--renderers", default="tiny,egl", help="comma-separated: tiny, egl")
    parser.add_argument("--physics", default="numpy,pybullet", help="comma-separated: numpy, pybullet")
    parser.add_argument("--paths", default="deferred,eager", help=f"comma-separated: {', '.join(PATHS)}")
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args()
    physics, paths = args.physics.split(","), args.paths.split(",")
    unknown = sorted(set(paths) - set(PATHS))
    if unknown:
        parser.error(f"unknown path(s) {', '.join(unknown)}: choose from {', '.join(PATHS)}")
    load_before = os.getloadavg()[0]
    runs = {
        (r, ph, fp): run(Path(args.mission), r, ph, fp, args.seed)
        for r in args.renderers.split(",")
        for ph in physics
        for fp in paths
    }
    load_after = os.getloadavg()[0]
    print(f"load average (1 min) before {load_before:.2f}, after {load_after:.2f} on {os.cpu_count()} cores")
    for (name, ph, fp), r in runs.items():
        shares = "  ".join(f"{k} {v:6.2f} s ({100 * v / r['wall_s']:4.1f} %)" for k, v in r["parts"].items())
        print(
            f"{name:5s} ({r['renderer']}, physics {ph}, frames {fp}): {r['outcome']}, {r['sim_s']:.1f} s "
            f"simulated in {r['wall_s']:.1f} s wall = {r['rtf']:.2f}x real time ({r['cpu_s']:.1f} s CPU = "
            f"{r['sim_s'] / r['cpu_s']:.2f}x); {r['frames']} frames ({r['rgb_frames']} with RGB "
            f"rasterised) at {r['ms_per_frame']:.0f} ms; {r['pybullet_steps']} of {r['physics_steps']} "
            f"steps in PyBullet\n      {shares}"
        )
    previous = ("tiny", "pybullet", "eager")
    base_key = previous if previous in runs else next(iter(runs))
    base = runs[base_key]
    mission_name = Path(args.mission).stem
    loadavg = round(max(load_before, load_after), 2)
    for (name, ph, fp), r in runs.items():
        figure = {
            "name": f"mission_{mission_name}_rtf_{name}_{ph}_{fp}",
            "value": round(r["rtf"], 3),
            "baseline_value": round(base["rtf"], 3),
            "baseline": "_".join(base_key),
            "ratio": round(r["rtf"] / base["rtf"], 3),
            "cpu_ratio": round(base["cpu_s"] / r["cpu_s"], 3),  # sim_s is the same: CPU s against CPU s
            "target_ratio": round(r["rtf"] / TARGET_RTF, 3),
            "target_ratio_cpu": round(r["sim_s"] / r["cpu_s"] / TARGET_RTF, 3),
            "renderer": r["renderer"],
            "physics": ph,
            "path": fp,
            "outcome": r["outcome"],
            "sim_s": round(r["sim_s"], 2),
            "wall_s": round(r["wall_s"], 2),
            "cpu_s": round(r["cpu_s"], 2),
            "ms_per_frame": round(r["ms_per_frame"], 1),
            "frames": r["frames"],
            "rgb_frames": r["rgb_frames"],
            "breakdown_s": {k: round(v, 3) for k, v in r["parts"].items()},
            "loadavg": loadavg,
        }
        print(json.dumps(figure))
    for (name, ph, fp), r in runs.items():
        old = runs.get((name, "pybullet", fp))
        if ph == "pybullet" or old is None:
            continue
        figure = {
            "name": f"mission_{mission_name}_physics_{ph}_{name}_{fp}",
            "value": round(r["parts"]["physics"], 3),  # wall s in physics over the mission
            "baseline_value": round(old["parts"]["physics"], 3),
            "baseline": "physics: pybullet",
            "ratio": round(old["parts"]["physics"] / r["parts"]["physics"], 3),  # times less wall time
            "us_per_step": round(1e6 * r["parts"]["physics"] / max(r["physics_steps"], 1), 2),
            "baseline_us_per_step": round(1e6 * old["parts"]["physics"] / max(old["physics_steps"], 1), 2),
            "pybullet_steps": r["pybullet_steps"],
            "physics_steps": r["physics_steps"],
            **_beside(r, old, loadavg),
        }
        print(json.dumps(figure))
    for (name, ph, fp), r in runs.items():
        old = runs.get((name, ph, "eager"))
        if fp == "eager" or old is None:
            continue
        figure = {
            "name": f"mission_{mission_name}_frames_{fp}_{name}_{ph}",
            "value": round(r["parts"]["rendering"], 3),  # wall s rendering over the mission
            "baseline_value": round(old["parts"]["rendering"], 3),
            "baseline": "frames: eager",
            "ratio": round(old["parts"]["rendering"] / r["parts"]["rendering"], 3),  # times less wall time
            "ms_per_frame": round(r["ms_per_frame"], 1),
            "baseline_ms_per_frame": round(old["ms_per_frame"], 1),
            "rgb_frames": r["rgb_frames"],
            "baseline_rgb_frames": old["rgb_frames"],
            "frames": r["frames"],
            "baseline_frames": old["frames"],
            "scene_s": round(r["parts"]["scene"], 3),
            "baseline_scene_s": round(old["parts"]["scene"], 3),
            **_beside(r, old, loadavg),
        }
        print(json.dumps(figure))


def _beside(run: dict[str, Any], baseline: dict[str, Any], loadavg: float) -> dict[str, Any]:
    """What every lever's figure reports of the whole mission, next to its baseline's."""
    return {
        "rtf": round(run["rtf"], 3),
        "baseline_rtf": round(baseline["rtf"], 3),
        "cpu_s": round(run["cpu_s"], 2),
        "baseline_cpu_s": round(baseline["cpu_s"], 2),
        "outcome": run["outcome"],
        "baseline_outcome": baseline["outcome"],
        "sim_s": round(run["sim_s"], 2),
        "baseline_sim_s": round(baseline["sim_s"], 2),
        "loadavg": loadavg,
    }


if __name__ == "__main__":
    main()
