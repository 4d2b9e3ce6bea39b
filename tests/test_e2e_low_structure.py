"""End-to-end: the stock mission on a low body (1.2 m high, turned 35°, off to one side; issue 13).

From the 1.0 m take-off altitude the view at the 1 m standoff reaches down only to ~0.46 m (before the
fix: one loop at 1.0 m, side coverage 0.973, all surfaces 0.699): the base loop now flies low enough for
its view to reach the foot, the end test waits for the loop to be complete, and ReturnHome lands at the
take-off point. One flight for the module (~240 s simulated).
"""

from __future__ import annotations

import numpy as np
import pytest
from e2e_worlds import WORLDS, base_loop_turn, fly_on


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return fly_on(WORLDS / "low_structure.yaml", tmp_path_factory.mktemp("low") / "run")


def test_the_mission_completes_without_touching_the_structure(flight: dict) -> None:
    assert flight["result"].outcome == "complete"
    assert flight["failure"] is None and flight["summary"]["collisions"] == 0
    assert flight["trace"].min_clearance() >= 0.5


def test_the_sides_are_covered_down_to_the_foot(flight: dict) -> None:
    summary = flight["summary"]
    assert summary["structures_inspected"] == 1
    assert summary["coverage"] >= 0.98  # side surfaces from the 0.2 m ground mask up


def test_a_full_base_loop_then_one_climb(flight: dict) -> None:
    assert base_loop_turn(flight["out"]) >= 300.0
    assert flight["summary"]["loops"] == 2


def test_the_vehicle_landed_where_it_took_off(flight: dict) -> None:
    np.testing.assert_allclose(flight["trace"].true_position[-1][:2], [0.0, 0.0], atol=0.3)
