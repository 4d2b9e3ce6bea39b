"""Fuzzing the world loader: damaged world files give a World or errors with a file and a line.

The same damage as tests/test_fuzz_missions.py, applied to the shipped worlds. A world that loads must
be usable: finite blocks of positive size, a bounded number of them, finite ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fuzz_yaml import assert_located, damaged, fuzz_settings
from hypothesis import given

from flie_bt.backends.pybullet.world import MAX_BLOCKS, world_from_text
from flie_bt.trees import MissionErrors

WORLDS = Path(__file__).resolve().parents[1] / "missions" / "worlds"
FUZZ = fuzz_settings(max_examples=100)


def _load(text: str) -> None:
    try:
        world = world_from_text(text, "fuzz_world.yaml")
    except MissionErrors as exc:
        assert_located(exc.errors)
        return
    _usable(world)


def _usable(world) -> None:
    assert world.structures
    assert 0 < len(world.boxes) <= MAX_BLOCKS
    for _, box in world.boxes:
        assert np.all(np.isfinite(box.center)) and np.all(box.size > 0) and np.isfinite(box.yaw)
    assert np.all(np.isfinite(world.start.position)) and np.isfinite(world.start.yaw)
    assert all(np.isfinite(s.volume) and s.volume > 0 for s in world.structures)


@pytest.mark.parametrize("name", ["single_structure.yaml", "multi_structure.yaml"])
def test_the_shipped_worlds_load(name):
    """A shipped world must load (not merely fail with located errors), and be usable."""
    world = world_from_text((WORLDS / name).read_text(encoding="utf-8"), name)
    _usable(world)


@FUZZ
@given(damaged((WORLDS / "single_structure.yaml").read_text(encoding="utf-8")))
def test_a_damaged_single_structure_world_is_accepted_or_rejected_with_located_errors(text):
    _load(text)


@FUZZ
@given(damaged((WORLDS / "multi_structure.yaml").read_text(encoding="utf-8")))
def test_a_damaged_multi_structure_world_is_accepted_or_rejected_with_located_errors(text):
    _load(text)
