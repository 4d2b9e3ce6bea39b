"""NMPC solve time in closed loop on the model: the chosen solver against CasADi's IPOPT, same run.

The vehicle (the NMPC's own RK4 model, yaw driven by the yaw loop) flies a sequence of view-pose-like
set points: a ring of poses 1 m from a structure's face, each held for 2 s, then a vertical step, as an
inspection loop does. Every solver variant flies its own copy of the loop; the variants are stepped
*interleaved* (each control step, every variant solves once) so that load from other processes on a
shared machine hits all of them alike. Every solve is timed with ``time.perf_counter`` around
``Nmpc.solve`` (the whole call: warm-start shift, solver, unpacking); the thread's CPU time is
recorded too (``cpu_*`` fields), which a loaded machine distorts less than wall time.

``rti`` runs the RTI step compiled to C (flie_bt/control/nmpc_codegen.py); ``rti_inproc`` is the same
step in process (``Nmpc(codegen=False)``, the path before it), timed in the same run. The compile is
timed once into an empty temporary cache (``compile_s``, with the library's size), so the figure shows
what a first use on a new machine costs.

Baselines: ``ipopt`` is IPOPT with CasADi's default options (print_level 0), warm-started from the same
shifted previous solution; ``ipopt_tuned`` additionally warm-starts the multipliers, starts the barrier
at mu = 1e-2 and stops at tol = 1e-4 (the tolerance the fast solvers effectively work to).

Usage: python benchmarks/nmpc.py [--steps 640] [--horizon 40] [--solvers rti,rti_inproc,sqp,fatrop]
The last lines are one JSON object per figure.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from flie_bt.control.model import discrete_model  # noqa: E402
from flie_bt.control.nmpc import Nmpc, NmpcParams, YawController  # noqa: E402

IPOPT_TUNED = {"ipopt": {"tol": 1e-4, "warm_start_init_point": "yes", "mu_init": 1e-2}}


def view_poses(n_per_ring: int = 8, rings: int = 2) -> list[tuple[np.ndarray, float]]:
    """Poses on rings of radius 1.6 m around (0, 0), facing the centre, 0.5 m apart vertically."""
    poses = []
    for r in range(rings):
        for i in range(n_per_ring):
            a = 2 * math.pi * i / n_per_ring
            pos = np.array([1.6 * math.cos(a), 1.6 * math.sin(a), 1.0 + 0.5 * r])
            poses.append((pos, math.remainder(a + math.pi, 2 * math.pi)))
    return poses


class Loop:
    """One closed loop: an NMPC variant, its simulated vehicle state and its timings."""

    def __init__(self, name: str, nmpc: Nmpc, start: np.ndarray, yaw: float) -> None:
        self.name, self.nmpc = name, nmpc
        self.x, self.yaw = start.copy(), yaw
        self.times: list[float] = []
        self.cpu_times: list[float] = []
        self.failures = 0
        self.yaw_loop = YawController()
        self.model = discrete_model(nmpc.params.dt, nmpc.params.model)

    def step(self, ref_pos: np.ndarray, ref_yaw: float) -> None:
        dt = self.nmpc.params.dt
        yaw_rate = self.yaw_loop.rate(self.yaw, ref_yaw)
        yaws = self.yaw_loop.predict(self.yaw, ref_yaw, self.nmpc.params.horizon, dt)
        c0 = time.thread_time()
        res = self.nmpc.solve(self.x, ref_pos, yaw_trajectory=yaws)
        self.cpu_times.append(time.thread_time() - c0)
        self.times.append(res.solve_time_s)
        self.failures += not res.ok
        u = np.array([res.thrust, res.roll_cmd, res.pitch_cmd])
        self.x = np.asarray(self.model(self.x, u, self.yaw)).ravel()
        self.yaw = math.remainder(self.yaw + yaw_rate * dt, 2 * math.pi)


def by_name_of(loops: list[Loop]) -> dict[str, Loop]:
    return {loop.name: loop for loop in loops}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=640, help="control steps (20 Hz)")
    ap.add_argument("--horizon", type=int, default=40)
    ap.add_argument("--solvers", default="rti,rti_inproc,sqp,fatrop", help="comma-separated fast variants")
    args = ap.parse_args()

    params = NmpcParams(horizon=args.horizon, dt=0.05)
    compile_s = so_bytes = None
    if "rti" in args.solvers.split(","):
        with tempfile.TemporaryDirectory() as tmp:  # an empty cache: this build compiles
            saved = os.environ.get("FLIE_BT_CACHE_DIR")
            os.environ["FLIE_BT_CACHE_DIR"] = tmp
            t0 = time.perf_counter()
            fresh = Nmpc(params, solver="rti")
            compile_s = time.perf_counter() - t0
            so_bytes = fresh.compiled.path.stat().st_size if fresh.compiled else None
            del fresh
            if saved is None:
                del os.environ["FLIE_BT_CACHE_DIR"]
            else:
                os.environ["FLIE_BT_CACHE_DIR"] = saved
        print(f"rti: build with compile {compile_s:.1f} s, library {so_bytes} bytes")
    poses = view_poses()
    start_pos, start_yaw = poses[0]
    start = np.r_[start_pos + np.array([0.3, 0.0, -0.3]), np.zeros(5)]
    variants = [(s, s.removesuffix("_inproc"), None) for s in args.solvers.split(",") if s]
    variants += [("ipopt", "ipopt", None), ("ipopt_tuned", "ipopt", IPOPT_TUNED)]
    loops = [
        Loop(name, Nmpc(params, solver=s, solver_options=o, codegen=name != "rti_inproc"), start, start_yaw)
        for name, s, o in variants
    ]
    if "rti" in by_name_of(loops) and by_name_of(loops)["rti"].nmpc.compiled is None:
        print("rti: no C compiler, the compiled variant runs in process")

    load_before = os.getloadavg()[0]
    hold = 40  # 2 s per view pose
    pair = [by_name_of(loops).get(n) for n in ("rti", "rti_inproc")]
    max_diff = 0.0  # largest |command difference| of the two RTI variants (each flies its own loop)
    for k in range(args.steps):
        ref_pos, ref_yaw = poses[(k // hold) % len(poses)]
        for loop in loops:
            loop.step(ref_pos, ref_yaw)
        if None not in pair:
            max_diff = max(max_diff, float(np.abs(pair[0].nmpc.last_input - pair[1].nmpc.last_input).max()))

    load_after = os.getloadavg()[0]
    print(f"load average (1 min) before {load_before:.2f}, after {load_after:.2f} on {os.cpu_count()} cores")
    by_name = {loop.name: loop for loop in loops}
    ref_states = np.array(by_name["ipopt"].x)
    stats = {}
    for loop in loops:
        t = np.array(loop.times[5:]) * 1e3  # skip the first cold-start solves
        cpu = np.array(loop.cpu_times[5:]) * 1e3
        stats[loop.name] = (
            float(np.median(t)),
            float(np.percentile(t, 99)),
            float(np.median(cpu)),
            float(np.percentile(t, 95)),
        )
        drift = float(np.abs(loop.x[:3] - ref_states[:3]).max())
        print(
            f"{loop.name:12s} median {stats[loop.name][0]:7.3f} ms  p95 {stats[loop.name][3]:7.3f} ms  "
            f"p99 {stats[loop.name][1]:7.3f} ms  "
            f"max {t.max():7.2f} ms  cpu median {stats[loop.name][2]:7.3f} ms  failures {loop.failures}  "
            f"|final p - ipopt's| {drift:.1e} m"
        )
    for name, _, _ in variants:
        if name.startswith("ipopt"):
            continue
        med, p99, cpu, _ = stats[name]
        tag = f"nmpc_{name}_N{args.horizon}_dt0.05"
        for base_name, suffix in (("ipopt", ""), ("ipopt_tuned", "_vs_tuned_ipopt")):
            base_med, _, base_cpu, _ = stats[base_name]
            figure = {
                "name": tag + suffix,
                "median_ms": round(med, 4),
                "baseline_median_ms": round(base_med, 4),
                "ratio": round(base_med / med, 2),
                "p99_ms": round(p99, 4),
                "baseline": base_name,
                "cpu_median_ms": round(cpu, 4),
                "baseline_cpu_median_ms": round(base_cpu, 4),
                "cpu_ratio": round(base_cpu / cpu, 2),
                "failures": by_name[name].failures,
                "loadavg": round(max(load_before, load_after), 2),
            }
            print(json.dumps(figure))
    if "rti" in stats and "rti_inproc" in stats:
        (med, p99, cpu, p95), (b_med, b_p99, b_cpu, b_p95) = stats["rti"], stats["rti_inproc"]
        figure = {
            "name": f"nmpc_rti_N{args.horizon}_dt0.05_compiled_vs_in_process",
            "median_ms": round(med, 4),
            "baseline_median_ms": round(b_med, 4),
            "ratio": round(b_med / med, 2),
            "p95_ms": round(p95, 4),
            "baseline_p95_ms": round(b_p95, 4),
            "p99_ms": round(p99, 4),
            "baseline_p99_ms": round(b_p99, 4),
            "cpu_median_ms": round(cpu, 4),
            "baseline_cpu_median_ms": round(b_cpu, 4),
            "cpu_ratio": round(b_cpu / cpu, 2),
            "baseline": "rti_inproc",
            "compiled": by_name["rti"].nmpc.compiled is not None,
            "compile_s": None if compile_s is None else round(compile_s, 2),
            "so_bytes": so_bytes,
            "max_abs_command_diff": round(max_diff, 6),
            "failures": by_name["rti"].failures,
            "loadavg": round(max(load_before, load_after), 2),
        }
        print(json.dumps(figure))


if __name__ == "__main__":
    main()
