"""World files: the shipped worlds meet the issue, ground truth is exact, errors are located."""

import math
from pathlib import Path

import numpy as np
import pytest

from flie_bt.backends.pybullet.world import Box, boxes_overlap, load_world, world_from_text
from flie_bt.config.errors import MissionErrors

WORLDS = Path(__file__).resolve().parents[1] / "missions" / "worlds"


def test_single_structure_world_matches_the_papers_mock_up():
    world = load_world(WORLDS / "single_structure.yaml")
    assert len(world.structures) == 1
    s = world.structures[0]
    assert 1.5 <= s.volume <= 3.0
    assert s.height >= 1.2
    # The MAV starts facing away from the structure (empty space ahead).
    ahead = np.array([math.cos(world.start.yaw), math.sin(world.start.yaw), 0.0])
    to_structure = np.mean(s.bounds, axis=0) - world.start.position
    assert ahead @ to_structure < 0
    assert world.distance(world.start.position[None, :])[0] > 1.5


def test_multi_structure_world_has_a_wall_with_a_gap_and_a_second_structure():
    world = load_world(WORLDS / "multi_structure.yaml")
    assert len(world.structures) >= 2
    wall = world.structures[0]
    ys = sorted({round(float(b.center[1]), 3) for b in wall.boxes})
    gaps = np.diff(ys)
    assert gaps.max() > 1.5  # a gap much wider than a block
    a, b = world.structures[0], world.structures[1]
    d = b.distance(a.surface_samples(0.1).points).min()
    assert 2.0 <= d <= 6.0  # "a few metres apart"


WALL_AND_L = """
name: test
start: {position: [0, 0], yaw_deg: 90}
structures:
  - name: box
    blocks:
      - {center: [5, 0, 0.5], size: [1, 2, 1]}
  - name: ell
    blocks:
      - {center: [0, 5, 0.25], size: [2, 1, 0.5]}
      - {center: [-0.5, 6, 0.25], size: [1, 1, 0.5]}
"""


def test_ground_truth_volume_and_surface_of_a_box_and_an_l_shape():
    world = world_from_text(WALL_AND_L)
    box, ell = world.structures
    assert box.volume == pytest.approx(2.0)
    assert ell.volume == pytest.approx(1.5)
    # A box on the ground exposes its sides and top: 2*(1*1 + 2*1) + 1*2 = 8 m².
    assert box.surface_samples(0.05).total_area == pytest.approx(8.0)
    # L of two touching blocks: the shared face and the bottoms are not surface.
    # sides: perimeter of the L (2+1+1+1+1+2 = 8 m) * 0.5 m high = 4 m²; top: 3 m².
    samples = ell.surface_samples(0.05)
    assert samples.total_area == pytest.approx(7.0)
    assert np.all(ell.distance(samples.points) < 1e-9)
    assert world.start.yaw == pytest.approx(math.pi / 2)


def test_wall_and_tower_primitives_expand_to_blocks():
    world = world_from_text(
        """
start: {position: [0, 0]}
structures:
  - name: w
    walls:
      - {origin: [0, 2], yaw_deg: 0, length: 1.8, height: 0.9, missing: [[1, 2]]}
    towers:
      - {center: [5, 5], footprint: [0.6, 0.6], height: 1.2, block_height: 0.3}
"""
    )
    (s,) = world.structures
    assert len(s.boxes) == 3 * 3 - 1 + 4
    assert s.volume == pytest.approx(8 * 0.6 * 0.3 * 0.3 + 0.6 * 0.6 * 1.2)
    tops = [b for b in s.boxes if b.center[2] > 0.7 and b.center[1] < 3]
    assert sorted(round(float(b.center[0]), 2) for b in tops) == [0.3, 1.5]  # column 1 of the top row missing


def test_separating_axis_overlap_test():
    a = Box(np.array([0.0, 0.0, 0.5]), np.ones(3))
    touching = Box(np.array([1.0, 0.0, 0.5]), np.ones(3))
    overlapping = Box(np.array([0.9, 0.0, 0.5]), np.ones(3))
    rotated = Box(np.array([1.2, 0.0, 0.5]), np.ones(3), yaw=math.pi / 4)  # corner reaches x = 0.49
    assert not boxes_overlap(a, touching)
    assert boxes_overlap(a, overlapping)
    assert boxes_overlap(a, rotated)


def _errors(text):
    with pytest.raises(MissionErrors) as info:
        world_from_text(text, "bad.yaml")
    return info.value.errors


def test_unknown_key_is_located_with_a_suggestion():
    errs = _errors(
        "start: {position: [0, 0]}\nstructures:\n  - name: a\n    blocks:\n      - {centre: [1, 1, 0.5]}\n"
    )
    err = next(e for e in errs if "unknown key" in e.message)
    assert any("missing required key 'center'" in e.message for e in errs)
    assert err.file == "bad.yaml"
    assert err.line == 5
    assert err.path == "structures[0].blocks[0].centre"
    assert err.suggestion == "center"


def test_bad_values_are_reported_together_with_their_lines():
    errs = _errors(
        """start: {position: [0, 0]}
structures:
  - name: a
    blocks:
      - {center: [1, 1], size: [1, 1, 1]}
      - {center: [3, 3, 0.5], size: [1, -1, 1]}
    walls:
      - {origin: [0, 5], length: 1.0, height: 0.6}
"""
    )
    by_path = {e.path: e for e in errs}
    assert by_path["structures[0].blocks[0].center"].line == 5
    assert by_path["structures[0].blocks[1].size"].line == 6
    assert "whole number" in by_path["structures[0].walls[0].length"].message
    assert by_path["structures[0].walls[0].length"].line == 8


def test_overlapping_blocks_and_missing_keys_are_errors():
    errs = _errors(
        """structures:
  - name: a
    blocks:
      - {center: [0, 0, 0.5], size: [1, 1, 1]}
      - {center: [0.5, 0, 0.5], size: [1, 1, 1]}
"""
    )
    messages = " | ".join(str(e) for e in errs)
    assert "missing required key 'start'" in messages
    assert "overlaps" in messages
    overlap = next(e for e in errs if "overlaps" in e.message)
    assert overlap.line == 5 and overlap.path == "structures[0].blocks[1]"


def test_yaml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("start: {position: [0, 0]\nstructures: []\n")
    with pytest.raises(MissionErrors) as info:
        load_world(path)
    assert info.value.errors[0].file == str(path)
    assert info.value.errors[0].line >= 1
