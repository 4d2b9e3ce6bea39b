"""The seen-space map: frames fused into occupied and free voxels, the ground left out, memory bounded."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.perception.seen_space import FREE, OCCUPIED, UNKNOWN, MapParams, SeenSpaceMap
from flie_bt.testing import box, scripted_backend

WALL = box(center=(2.1, 0.0, 1.5), size=(0.2, 3.0, 3.0))  # near face at x = 2.0


def wall_map(params: MapParams | None = None) -> SeenSpaceMap:
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True, resolution=(424, 240), max_depth=6.0)
    frame = backend.frame()
    seen = SeenSpaceMap(params)
    seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
    return seen


def test_a_frame_marks_the_wall_occupied_the_way_to_it_free_and_behind_it_unknown() -> None:
    seen = wall_map()
    states = seen.states(np.array([[2.05, 0.0, 1.0], [1.0, 0.0, 1.0], [0.6, 0.2, 1.1], [3.0, 0.0, 1.0]]))
    assert states.tolist() == [OCCUPIED, FREE, FREE, UNKNOWN]
    occupied = seen.occupied_in(np.array([-10, -10, -10]), np.array([10, 10, 10]))
    assert len(occupied) > 100
    assert np.all(np.abs(occupied[:, 0] - 2.05) < 1e-9)  # only the wall's face voxels, none elsewhere


def test_the_ground_carves_free_space_but_is_not_an_obstacle() -> None:
    backend = scripted_backend([], start=(0, 0, 1), flying=True, resolution=(424, 240), max_depth=6.0)
    frame = backend.frame()
    seen = SeenSpaceMap()
    hits, free = seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
    assert hits == 0 and free > 0 and seen.occupied_count() == 0
    axes = [np.arange(1.0, 3.0, 0.1), np.arange(-0.5, 0.5, 0.1), np.arange(0.3, 0.9, 0.1)]
    below = seen.states(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3) + 0.05)
    assert np.count_nonzero(below == FREE) > 0.2 * len(below) and not np.any(below == OCCUPIED)


def test_a_voxel_seen_through_three_times_is_free_again_once_is_not_enough() -> None:
    seen = SeenSpaceMap()
    ghost = np.array([[1.05, 0.05, 1.05]])
    seen.insert_points(np.array([0.0, 0.0, 1.0]), ghost)
    assert seen.states(ghost).tolist() == [OCCUPIED]
    behind = np.array([[3.05, 0.05, 1.05]])
    for passes, expected in ((1, OCCUPIED), (2, OCCUPIED), (3, FREE)):
        seen.insert_points(np.array([0.0, 0.0, 1.0]), behind)
        assert seen.states(ghost).tolist() == [expected], passes


def test_a_far_hit_is_undecided_until_another_frame_confirms_it_a_near_hit_counts_at_once() -> None:
    """Beyond 3.16 m (the D455's σ = 0.005·Z² over half a 0.1 m voxel) one frame's hit is a guess."""
    seen = SeenSpaceMap()
    assert seen.params.far_range == pytest.approx(10**0.5)
    origin = np.array([0.0, 0.0, 1.0])
    far, near = np.array([[4.05, 0.05, 1.05]]), np.array([[2.05, 0.05, 1.05]])
    seen.insert_points(origin, np.vstack([far, near]))
    assert seen.states(np.vstack([far, near])).tolist() == [UNKNOWN, OCCUPIED]
    assert len(seen.occupied_in(np.array([3.5, -1, 0]), np.array([4.5, 1, 2]))) == 0
    seen.insert_points(origin + np.array([0.0, 0.3, 0.0]), far)  # another frame sees it there too
    assert seen.states(far).tolist() == [OCCUPIED]
    seen = SeenSpaceMap(MapParams(depth_noise=0.0))  # off: every hit at once, as before
    seen.insert_points(origin, far)
    assert seen.states(far).tolist() == [OCCUPIED]


def test_a_noisy_wall_seen_from_far_leaves_fewer_ghosts_in_front_of_it() -> None:
    """Frames of a wall 5 m away with the D455's noise: the hits 2-3 σ in front of it (0.25-0.4 m)
    stay obstacles where each lands once; with far hits confirmed by a second frame almost none do."""
    wall = box(center=(5.1, 0.0, 1.5), size=(0.2, 6.0, 3.0))  # near face at x = 5.0
    ghosts = {}
    for noise in (0.0, 0.005):
        backend = scripted_backend(
            [wall], start=(0, 0, 1.5), flying=True, resolution=(424, 240), max_depth=6.0, depth_noise=0.005
        )
        seen = SeenSpaceMap(MapParams(depth_noise=noise))
        for _ in range(4):
            frame = backend.frame()
            seen.insert_depth(frame.depth, frame.intrinsics, frame.T_world_optical)
            backend.advance(0.5)
        occupied = seen.occupied_in(np.array([0, -10, 0.3]), np.array([10, 10, 10]))
        assert np.count_nonzero(np.abs(occupied[:, 0] - 5.05) < 0.11) > 500  # the wall's face is there
        ghosts[noise] = np.count_nonzero(occupied[:, 0] < 4.75)
    assert ghosts[0.0] > 20 and ghosts[0.005] * 5 < ghosts[0.0], ghosts


def test_the_occupied_query_follows_every_change_it_caches_per_chunk() -> None:
    """occupied_in after hits, misses and mark_free: what the voxel states say, each time."""
    seen = SeenSpaceMap()
    everywhere = (np.array([-10, -10, -10]), np.array([10, 10, 10]))

    def occupied() -> set[tuple[float, ...]]:
        return {tuple(np.round(c, 3)) for c in seen.occupied_in(*everywhere)}

    ghost = np.array([[1.05, 0.05, 1.05], [1.25, 0.05, 1.05]])
    seen.insert_points(np.array([0.0, 0.0, 1.0]), ghost)
    assert occupied() == {(1.05, 0.05, 1.05), (1.25, 0.05, 1.05)}
    seen.mark_free(np.array([3.0, 3.0, 1.0]), 0.3)  # elsewhere: the cache stands, the answer too
    assert occupied() == {(1.05, 0.05, 1.05), (1.25, 0.05, 1.05)}
    seen.mark_free(np.array([1.05, 0.05, 1.05]), 0.05)  # the body there: that voxel is free now
    assert occupied() == {(1.25, 0.05, 1.05)}
    for _ in range(3):  # hit again (three hits undo a certain free), then the body there again
        seen.insert_points(np.array([0.0, 0.0, 1.0]), ghost[:1])
    assert occupied() == {(1.05, 0.05, 1.05), (1.25, 0.05, 1.05)}
    seen.mark_free(np.array([1.05, 0.05, 1.05]), 0.05)
    assert occupied() == {(1.25, 0.05, 1.05)}
    for _ in range(3):  # three rays through the other: free again
        seen.insert_points(np.array([0.0, 0.0, 1.0]), np.array([[3.05, 0.05, 1.05]]))
    assert occupied() == {(3.05, 0.05, 1.05)}


def test_invalid_pixels_and_out_of_range_depth_are_ignored() -> None:
    seen = SeenSpaceMap()
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True, resolution=(424, 240), max_depth=6.0)
    frame = backend.frame()
    depth = frame.depth.copy()
    depth[:, :100] = np.nan
    depth[:, 100:200] = 0.2  # nearer than the D455's 0.4 m
    depth[:, 200:300] = 9.0  # beyond the map's 6 m
    seen.insert_depth(depth, frame.intrinsics, frame.T_world_optical)
    occupied = seen.occupied_in(np.array([-10, -10, -10]), np.array([10, 10, 10]))
    assert len(occupied) and np.all(np.abs(occupied[:, 0] - 2.05) < 1e-9)


def test_memory_never_exceeds_the_bound_the_farthest_chunks_go_first() -> None:
    seen = SeenSpaceMap(MapParams(max_memory_mb=0.25))  # 64 chunks of 16³ voxels
    for x in np.arange(0.0, 40.0, 1.6):  # a 40 m line of walls: 25 x 2 chunks and their free rays
        walls = np.array([[x + 0.05, 0.05, 1.05], [x + 0.05, 0.05, 2.7]])
        seen.insert_points(np.array([x, -2.0, 1.0]), walls)
        assert seen.nbytes <= 0.25 * 2**20 + seen.max_chunks * 24
    assert seen.evicted > 0 and seen.chunks == seen.max_chunks
    last = np.array([[38.45, 0.05, 1.05]])
    assert seen.states(last).tolist() == [OCCUPIED]  # what was seen last is kept
    assert seen.states(np.array([[0.05, 0.05, 1.05]])).tolist() == [UNKNOWN]  # the far start went


def test_a_50_by_50_by_10_m_mission_fits_in_200_mb() -> None:
    seen = SeenSpaceMap(MapParams(depth_noise=0.0))  # 0.1 m voxels, 200 MB; every hit counts at once
    # Every chunk of the volume a 50 x 50 x 10 m mission can see (6 m beyond it on every side) touched.
    axes = [np.arange(-6.0, 56.0, 1.6), np.arange(-6.0, 56.0, 1.6), np.arange(0.3, 16.0, 1.6)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3) + 0.05
    for z in axes[2]:
        layer = grid[np.abs(grid[:, 2] - (z + 0.05)) < 1e-9]
        seen.insert_points(np.array([25.0, 25.0, z + 0.05]), layer)
    assert seen.evicted == 0
    assert seen.nbytes <= 200 * 2**20
    assert seen.states(grid[:5]).tolist() == [OCCUPIED] * 5


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="voxel_size"):
        MapParams(voxel_size=0.0)
    with pytest.raises(ValueError, match="min_range"):
        MapParams(min_range=7.0)
