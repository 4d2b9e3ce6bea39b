"""End-to-end: the stock mission on the mock-up built of plain (untextured) blocks (issue 13).

ORB finds ~80 descriptors a frame on plain blocks and its score is noise: before the fix a false revisit
half-way round cut the base loop short, the end test fired, and E3 flew from the base straight towards
the far side of the cut-short loop, through the structure (collision at 60 s, coverage 0.73). Now a
revisit needs the loop's geometry, E3 follows the flown path, and ReturnHome lands at the take-off
point. One flight for the module (~220 s simulated).
"""

from __future__ import annotations

import numpy as np
import pytest
from e2e_worlds import WORLDS, base_loop_turn, fly_on


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return fly_on(WORLDS / "plain_mockup.yaml", tmp_path_factory.mktemp("plain") / "run")


def test_the_mission_completes_without_touching_the_structure(flight: dict) -> None:
    assert flight["result"].outcome == "complete"
    assert flight["failure"] is None and flight["summary"]["collisions"] == 0
    assert flight["trace"].min_clearance() >= 0.5


def test_the_base_loop_went_all_the_way_round_before_the_first_climb(flight: dict) -> None:
    assert base_loop_turn(flight["out"]) >= 300.0
    assert flight["summary"]["loops"] == 2


def test_the_structure_is_covered(flight: dict) -> None:
    summary = flight["summary"]
    assert summary["structures_inspected"] == 1
    assert summary["coverage"] >= 0.98


def test_e3_backtracked_and_the_vehicle_landed_where_it_took_off(flight: dict) -> None:
    seq = flight["trace"].sequence()
    assert seq.index("ExploreE3") < seq.index("Land")
    np.testing.assert_allclose(flight["trace"].true_position[-1][:2], [0.0, 0.0], atol=0.3)
