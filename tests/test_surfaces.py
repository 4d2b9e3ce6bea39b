"""The surface ledger: what was seen (and from which side), what was in P_c, what was never inspected."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.perception.surfaces import SurfaceLedger


def face(x: float, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """Points on the plane x = ``x``."""
    yy, zz = np.meshgrid(ys, zs)
    return np.column_stack([np.full(yy.size, x), yy.ravel(), zz.ravel()])


WALL = face(2.03, np.arange(-1.0, 1.0, 0.05), np.arange(0.5, 1.5, 0.05))  # 20 x 10 voxels of 0.1 m


def test_a_surface_seen_twice_and_never_in_p_c_is_uninspected_and_faces_the_camera():
    ledger = SurfaceLedger()
    for _ in range(2):
        ledger.add_frame(np.array([-1.0, 0.0, 1.0]), WALL, np.zeros((0, 3)))
    missed, facing = ledger.uninspected(min_frames=2)
    assert len(missed) == 200
    np.testing.assert_allclose(missed[:, 0], 2.05)  # the voxel centres
    assert np.all(facing[:, 0] < -0.9)  # the camera was at -x: the surface faces -x
    np.testing.assert_allclose(np.linalg.norm(facing, axis=1), 1.0)


def test_one_frame_is_not_enough_and_a_frame_counts_once_per_voxel():
    """A depth outlier rarely lands twice in the same voxel; a surface is seen frame after frame."""
    ledger = SurfaceLedger()
    ledger.add_frame(np.array([-1.0, 0.0, 1.0]), np.vstack([WALL, WALL]), np.zeros((0, 3)))
    assert len(ledger.uninspected(min_frames=2)[0]) == 0
    assert len(ledger.seen(min_frames=1)) == 200


def test_what_was_in_p_c_or_within_a_voxel_of_it_is_inspected():
    ledger = SurfaceLedger()
    left = WALL[WALL[:, 1] < 0.0]
    for _ in range(2):
        ledger.add_frame(np.array([-1.0, 0.0, 1.0]), WALL, left)
    missed, _ = ledger.uninspected(min_frames=2)
    assert missed[:, 1].min() > 0.1  # the column at y 0..0.1 is within a voxel of P_c
    assert len(missed) == 9 * 10


@pytest.mark.parametrize("compact_points", [1, 10**9])
def test_compacting_early_or_late_gives_the_same_account(compact_points):
    ledger = SurfaceLedger(compact_points=compact_points)
    for origin in ([-1.0, 0.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0]):
        ledger.add_frame(np.array(origin), WALL, WALL[:10])
    missed, facing = ledger.uninspected(min_frames=3)
    reference = SurfaceLedger()
    for origin in ([-1.0, 0.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0]):
        reference.add_frame(np.array(origin), WALL, WALL[:10])
    expected, expected_facing = reference.uninspected(min_frames=3)
    order, expected_order = np.lexsort(missed.T), np.lexsort(expected.T)
    np.testing.assert_allclose(missed[order], expected[expected_order])
    np.testing.assert_allclose(facing[order], expected_facing[expected_order])
    assert ledger.frames == 3 and ledger.nbytes > 0


def test_keys_round_trip_negative_coordinates():
    ledger = SurfaceLedger()
    points = np.array([[-3.21, 4.56, 0.25], [10.0, -20.0, 3.0]])
    centres = ledger.centres_of(ledger.keys_of(points))
    assert np.all(np.abs(centres - points) <= 0.05 + 1e-9)
