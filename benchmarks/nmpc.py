"""NMPC solve time in closed loop on the model: the chosen solver against CasADi's IPOPT, same run.

The vehicle (the NMPC's own RK4 model, yaw driven by the yaw loop) flies a sequence of view-pose-like
set points: a ring of poses 1 m from a structure's face, each held for 2 s, then a vertical step, as an
inspection loop does. Every solver variant flies its own copy of the loop; the variants are stepped
*interleaved* (each control step, every variant solves once) so that load from other processes on a
shared machine hits all of them alike. Every solve is timed with ``time.perf_counter`` around
``Nmpc.solve`` (the whole call: warm-start shift, solver, unpacking).

Baselines: ``ipopt`` is IPOPT with CasADi's default options (print_level 0), warm-started from the same
shifted previous solution; ``ipopt_tuned`` additionally warm-starts the multipliers, starts the barrier
at mu = 1e-2 and stops at tol = 1e-4 (the tolerance the fast solvers effectively work to).

Usage: python benchmarks/nmpc.py [--steps 600] [--horizon 40] [--solvers rti,sqp,fatrop]
The last lines are one JSON object per figure.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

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
        self.failures = 0
        self.yaw_loop = YawController()
        self.model = discrete_model(nmpc.params.dt, nmpc.params.model)

    def step(self, ref_pos: np.ndarray, ref_yaw: float) -> None:
        dt = self.nmpc.params.dt
        yaw_rate = self.yaw_loop.rate(self.yaw, ref_yaw)
        yaws = self.yaw_loop.predict(self.yaw, ref_yaw, self.nmpc.params.horizon, dt)
        res = self.nmpc.solve(self.x, ref_pos, yaw_trajectory=yaws)
        self.times.append(res.solve_time_s)
        self.failures += not res.ok
        u = np.array([res.thrust, res.roll_cmd, res.pitch_cmd])
        self.x = np.asarray(self.model(self.x, u, self.yaw)).ravel()
        self.yaw = math.remainder(self.yaw + yaw_rate * dt, 2 * math.pi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=640, help="control steps (20 Hz)")
    ap.add_argument("--horizon", type=int, default=40)
    ap.add_argument("--solvers", default="rti,sqp,fatrop", help="comma-separated fast variants")
    args = ap.parse_args()

    params = NmpcParams(horizon=args.horizon, dt=0.05)
    poses = view_poses()
    start_pos, start_yaw = poses[0]
    start = np.r_[start_pos + np.array([0.3, 0.0, -0.3]), np.zeros(5)]
    variants = [(s, s, None) for s in args.solvers.split(",") if s]
    variants += [("ipopt", "ipopt", None), ("ipopt_tuned", "ipopt", IPOPT_TUNED)]
    loops = [
        Loop(name, Nmpc(params, solver=s, solver_options=o), start, start_yaw) for name, s, o in variants
    ]

    hold = 40  # 2 s per view pose
    for k in range(args.steps):
        ref_pos, ref_yaw = poses[(k // hold) % len(poses)]
        for loop in loops:
            loop.step(ref_pos, ref_yaw)

    by_name = {loop.name: loop for loop in loops}
    ref_states = np.array(by_name["ipopt"].x)
    stats = {}
    for loop in loops:
        t = np.array(loop.times[5:]) * 1e3  # skip the first cold-start solves
        stats[loop.name] = (float(np.median(t)), float(np.percentile(t, 99)))
        drift = float(np.abs(loop.x[:3] - ref_states[:3]).max())
        print(
            f"{loop.name:12s} median {stats[loop.name][0]:7.3f} ms  p99 {stats[loop.name][1]:7.3f} ms  "
            f"max {t.max():7.2f} ms  failures {loop.failures}  |final p - ipopt's| {drift:.1e} m"
        )
    base, tuned = stats["ipopt"][0], stats["ipopt_tuned"][0]
    for name, _, _ in variants:
        if name.startswith("ipopt"):
            continue
        med, p99 = stats[name]
        tag = f"nmpc_{name}_N{args.horizon}_dt0.05"
        print(
            json.dumps(
                {
                    "name": tag,
                    "median_ms": round(med, 4),
                    "baseline_median_ms": round(base, 4),
                    "ratio": round(base / med, 2),
                    "p99_ms": round(p99, 4),
                    "baseline": "ipopt",
                }
            )
        )
        print(
            json.dumps(
                {
                    "name": tag + "_vs_tuned_ipopt",
                    "median_ms": round(med, 4),
                    "baseline_median_ms": round(tuned, 4),
                    "ratio": round(tuned / med, 2),
                    "p99_ms": round(p99, 4),
                    "baseline": "ipopt_tuned",
                }
            )
        )


if __name__ == "__main__":
    main()
