"""A synthetic inspection run, recorded through :class:`RunDirWriter`: for tests, docs and demos.

Why: the report's pieces (telemetry, cloud, shape, metrics, plots, summary) must be exercised end to end
without a simulator. The "drone" flies level loops around a box at a fixed standoff, facing it, with a
little tracking lag and noise; each step it "sees" the side-surface samples in its camera's range and
field of view (86° wide), with 5 mm noise, voxelised at 0.05 m like the real filter. Deterministic for
a given seed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flie_bt.report.run_dir import RunDirWriter
from flie_bt.report.shape import voxel_downsample
from flie_bt.report.truth import StructureTruth, box_truth


@dataclass(frozen=True)
class _State:
    position: np.ndarray
    yaw: float
    velocity: np.ndarray
    roll: float = 0.0
    pitch: float = 0.0


@dataclass(frozen=True)
class _Ref:
    position: np.ndarray
    yaw: float


@dataclass(frozen=True)
class _Nmpc:
    ok: bool
    solve_time_s: float
    status: str


def _loop_point(s: float, half: np.ndarray, d: float) -> tuple[np.ndarray, float]:
    """Point at arc length s on the rounded rectangle at distance d around a box of half sizes ``half``."""
    a, b = half
    segs = [
        2 * b,
        0.5 * math.pi * d,
        2 * a,
        0.5 * math.pi * d,
        2 * b,
        0.5 * math.pi * d,
        2 * a,
        0.5 * math.pi * d,
    ]
    s = s % sum(segs)
    corners = [(a, b), (-a, b), (-a, -b), (a, -b)]
    starts = [(a + d, -b), (a, b + d), (-a - d, b), (-a, -b - d)]
    dirs = [(0, 1), (-1, 0), (0, -1), (1, 0)]
    for k in range(4):
        if s <= segs[2 * k]:
            p = np.array(starts[k]) + s * np.array(dirs[k])
            inward = -np.array([dirs[k][1], -dirs[k][0]])
            return p, math.atan2(inward[1], inward[0])
        s -= segs[2 * k]
        if s <= segs[2 * k + 1]:
            c = np.array(corners[k])
            ang = (k * math.pi / 2) + s / d
            p = c + d * np.array([math.cos(ang), math.sin(ang)])
            return p, math.atan2(-math.sin(ang), -math.cos(ang))
        s -= segs[2 * k + 1]
    raise AssertionError  # pragma: no cover


def synthetic_structure() -> StructureTruth:
    """The box the synthetic run inspects: 1.2 x 1.2 x 1.5 m at (3, 0)."""
    return box_truth("block", (3.0, 0.0, 0.75), (1.2, 1.2, 1.5))


def visible_points(
    samples: np.ndarray,
    normals: np.ndarray,
    position: np.ndarray,
    yaw: float,
    rng: np.random.Generator,
    max_range: float = 1.5,
    hfov: float = math.radians(86.0),
    vfov: float = math.radians(57.0),
    noise: float = 0.005,
) -> np.ndarray:
    """Samples a level camera at ``position``/``yaw`` sees: in range, in the FOV, facing it, z > 0.2."""
    rel = samples - position
    fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    z = rel @ fwd
    ok = (z > 0.3) & (z < max_range) & (samples[:, 2] > 0.2)
    ok &= np.abs(np.arctan2(rel @ left, z)) < hfov / 2
    ok &= np.abs(np.arctan2(rel[:, 2], z)) < vfov / 2
    ok &= np.einsum("ij,ij->i", normals, rel) < 0
    pts = samples[ok] + rng.normal(0.0, noise, (int(ok.sum()), 3))
    return voxel_downsample(pts, 0.05)


def synthetic_run(
    run_dir: str | os.PathLike[str],
    seed: int = 0,
    levels: Sequence[float] = (0.55, 1.05),
    standoff: float = 1.0,
    dt: float = 0.05,
    speed: float = 0.5,
    finish: bool = True,
    steps: int | None = None,
    plots: bool = True,
) -> RunDirWriter:
    """Record the synthetic mission into ``run_dir``; returns the recorder (finished unless asked not).

    ``steps`` stops early (to simulate a run killed mid-way, call with ``finish=False``).
    """
    rng = np.random.default_rng(seed)
    box = synthetic_structure()
    center = box.boxes[0, :3]
    half = box.boxes[0, 3:5] / 2
    side = box.side_mask()
    samples, normals = box.surface_points[side], box.surface_normals[side]
    loop_len = 4 * (2 * half[0]) + 2 * math.pi * standoff
    rec = RunDirWriter(Path(run_dir), truth=[box], info={"mission": "synthetic", "seed": seed})
    t, k = 0.0, 0
    pos = np.array([center[0] + half[0] + standoff, center[1], levels[0]])
    view_pose = 0
    for li, z in enumerate(levels):
        n = int(loop_len / (speed * dt))
        for i in range(n):
            if steps is not None and k >= steps:
                return rec
            s = i * speed * dt
            xy, yaw_ref = _loop_point(s + 0.1, half, standoff)
            ref = _Ref(np.array([center[0] + xy[0], center[1] + xy[1], z]), yaw_ref)
            new = pos + 0.5 * (ref.position - pos) + rng.normal(0.0, 0.003, 3)
            vel = (new - pos) / dt
            pos = new
            yaw = yaw_ref + rng.normal(0.0, 0.02)
            cloud = visible_points(samples, normals, pos, yaw, rng)
            if i % 10 == 0:
                rec.add_cloud(cloud)
                view_pose += 1
            dist = float(np.min(np.linalg.norm(cloud - pos, axis=1))) if len(cloud) else None
            similarity = threshold = None
            revisit = False
            if i % 10 == 0:
                similarity = float(np.clip(0.25 + 0.1 * rng.standard_normal(), 0.0, 1.0))
                if i >= n - 10:
                    similarity, revisit = 0.7, li < len(levels) - 1
            threshold = 0.6 if i < 60 else 0.31
            rec.step(
                t,
                _State(pos.copy(), math.atan2(math.sin(yaw), math.cos(yaw)), vel),
                ref,
                dist_poi=dist,
                similarity=similarity,
                threshold=threshold,
                revisit=revisit,
                behaviour="Inspect",
                loop=li + 1,
                view_pose=view_pose,
                nmpc=_Nmpc(ok=(k % 97) != 50, solve_time_s=0.004 + 0.001 * (k % 3), status="ok"),
                fault="drift" if 100 <= k < 110 else "",
            )
            t += dt
            k += 1
    if finish:
        rec.finish("success", plots=plots)
    return rec
