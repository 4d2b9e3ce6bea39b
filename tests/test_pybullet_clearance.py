"""The clearance between the vehicle's bounding sphere and the world's boxes (where contacts can be)."""

import math

import numpy as np
import pytest

from flie_bt.backends.pybullet.clearance import Clearance
from flie_bt.backends.pybullet.scene import scene_boxes
from flie_bt.backends.pybullet.world import world_from_text

WORLD = world_from_text(
    """
start: {position: [0, 0], yaw_deg: 0}
ground: {texture: false}
structures:
  - name: block
    blocks:
      - {center: [3.0, 0, 2.5], size: [1.0, 2.0, 1.0], yaw_deg: 90}  # off the ground: the block nearest
"""
)


@pytest.fixture
def clearance():
    return Clearance(*scene_boxes(WORLD), radius=0.3)


def test_the_ground_is_the_nearest_surface_low_down(clearance):
    assert clearance.distance((0.0, 0.0, 1.0)) == pytest.approx(0.7)
    assert clearance.distance((0.0, 0.0, 0.3)) == pytest.approx(0.0, abs=1e-12)
    assert clearance.distance((0.0, 0.0, 0.1)) < 0.0  # the sphere reaches into the ground


def test_a_yawed_block_is_measured_in_its_own_axes(clearance):
    """Yawed 90°, the 2 m side of the block lies along x: its face is 1 m from its centre, not 0.5 m."""
    assert clearance.distance((5.0, 0.0, 2.5)) == pytest.approx(1.0 - 0.3)
    assert clearance.distance((3.0, 1.5, 2.5)) == pytest.approx(1.0 - 0.3)
    corner = np.array([4.0, 0.5, 2.5]) + np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    assert clearance.distance(corner) == pytest.approx(1.0 - 0.3)
    assert clearance.distance((3.0, 0.0, 2.5)) < -0.3  # inside the block
