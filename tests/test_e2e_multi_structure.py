"""End-to-end: ``missions/multi_structure.yaml`` (a broken wall and a tower) flown in PyBullet, headless.

The wall's 2.4 m breach is wider than twice the standoff: the inspection stops at each side of it
(Inspect's ``edge_check``), E1 finds the continuation across and the *same* inspection re-engages there;
after the wall, E3 finds the tower. One flight per module (about 1-2 min wall on a 2-core machine),
judged by the run directory's ``summary.json`` and by the simulation's ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_e2e_single_structure import fly

MISSION = Path(__file__).resolve().parents[1] / "missions" / "multi_structure.yaml"


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return fly(MISSION, tmp_path_factory.mktemp("multi") / "run")


def bridges(trace) -> list[tuple[float, int, float]]:
    """(time, level, POI jump) of every E1 success: how far (horizontally) the first POI of the resumed
    inspection lies from the edge POI where it stopped. Across the 2.4 m breach it is about 2.4 m; a
    resume at a wall's end (nothing beyond it) gives about 0."""
    out = []
    t = np.asarray(trace.t)
    inspecting = trace.inspecting()
    for t_e1 in trace.ended("ExploreE1"):
        i = int(np.searchsorted(t, t_e1))
        edge = trace.poi[i]
        later = [
            j
            for j in range(i + 1, len(t))
            if inspecting[j]
            and trace.poi[j] is not None
            and trace.poi[j] is not edge
            and not np.array_equal(trace.poi[j], edge)
        ]
        if edge is None or not later:
            continue
        jump = float(np.linalg.norm(trace.poi[later[0]][:2] - edge[:2]))
        out.append((float(t[i]), trace.level[i], jump))
    return out


def test_the_mission_completes(flight: dict) -> None:
    assert flight["result"].outcome == "complete"
    assert flight["summary"]["outcome"] == "complete"


def test_no_collision_and_clearance_of_half_a_metre(flight: dict) -> None:
    assert flight["failure"] is None
    assert flight["summary"]["collisions"] == 0
    assert flight["trace"].min_clearance() >= 0.5
    assert flight["summary"]["min_clearance_m"] >= 0.5


def test_standoff_error_while_inspecting(flight: dict) -> None:
    assert flight["summary"]["standoff_error_mean_m"] <= 0.05
    assert flight["trace"].true_standoff_error(1.0) <= 0.05


def test_e1_reengages_the_inspection_across_the_breach_on_every_level(flight: dict) -> None:
    """Both sides of the breach (front and back), on every level: E1 succeeded and the inspection resumed
    on the other side of the gap (its first POI 2 m or more from the edge), within the same inspection.
    Three levels: the base loop flies low enough to see the foot (0.64 m), then 1.2 m and 1.9 m or so."""
    trace = flight["trace"]
    across = [(t, level) for t, level, jump in bridges(trace) if jump > 2.0]
    assert {level for _, level in across} == {0, 1, 2}, bridges(trace)
    assert len(across) >= 6, bridges(trace)
    wall_done = [t for t, c, _, s in trace.events if c == "Inspect" and s == "SUCCESS"]
    assert wall_done and all(t < wall_done[0] for t, _ in across), (across, wall_done)  # one inspection


def test_e3_finds_the_tower_after_the_wall(flight: dict) -> None:
    trace = flight["trace"]
    first_tower = next(
        i
        for i, (b, n, c) in enumerate(zip(trace.behaviour, trace.nearest, trace.clearance, strict=True))
        if b == "Inspect" and n == "tower" and abs(c - 1.0) < 0.25
    )
    before = [b for b in trace.behaviour[:first_tower] if b.startswith("Explore")]
    assert before[-1] == "ExploreE3"


def test_scene_recognition_climbs_on_both_structures(flight: dict) -> None:
    """Three loops (levels) on the 2.1 m wall from its foot up, two on the 1.8 m tower; each climb was a
    scene-recognition revisit."""
    assert flight["summary"]["loops"] == 5
    assert flight["trace"].revisits >= 2


def test_every_structure_is_inspected(flight: dict) -> None:
    summary = flight["summary"]
    assert summary["structures_inspected"] == summary["structures_total"] == 2
    assert set(flight["trace"].inspected_structures(1.0)) == {"wall", "tower"}


def test_coverage_and_volume(flight: dict) -> None:
    """Measured 0.978 and -4.9 % (docs/report.md): coverage >= 0.95 and the volume within 10 %."""
    summary = flight["summary"]
    assert summary["coverage"] >= 0.95, summary["coverage_per_structure"]
    assert min(summary["coverage_per_structure"].values()) >= 0.9, summary["coverage_per_structure"]
    assert abs(summary["volume_error"]) <= 0.10, summary["volume_error"]
