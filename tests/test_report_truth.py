"""Ground-truth records: samplers, side masks, npz round trip, conversion from a world."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from flie_bt.report.truth import (
    StructureTruth,
    box_surface,
    box_truth,
    load_truth,
    polygon_area,
    prism_surface,
    save_truth,
    truth_from_world,
)

L = [(0, 0), (1.2, 0), (1.2, 0.6), (0.6, 0.6), (0.6, 1.2), (0, 1.2)]


def test_box_samples_lie_on_faces_with_outward_normals():
    p, n = box_surface((1.0, 2.0, 0.5), (1.0, 0.5, 1.0), yaw=0.7, spacing=0.05)
    assert len(p) == 2 * (10 * 20 + 20 * 20 + 20 * 10)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", p - [1.0, 2.0, 0.5], n) > 0)  # outward
    s = box_truth("b", (0, 0, 0.5), (1, 1, 1))
    assert s.side_mask().sum() == 4 * 400 and s.volume == 1.0 and s.boxes.shape == (1, 7)


def test_prism_samples():
    assert polygon_area(L) == pytest.approx(1.08)
    p, n = prism_surface(L, 0.0, 1.0, 0.05, top=False, bottom=False)
    assert np.allclose(n[:, 2], 0) and p[:, 2].min() > 0 and p[:, 2].max() < 1
    assert len(p) == 96 * 20  # perimeter 4.8 m / 0.05, times 20 rows
    _, n2 = prism_surface(L, 0.0, 1.0, 0.05)
    assert (n2[:, 2] == 1).sum() == pytest.approx(1.08 / 0.05**2, rel=0.02)


def test_npz_round_trip(tmp_path):
    a = box_truth("a", (0, 0, 0.5), (1, 1, 1))
    p, n = prism_surface(L, 0, 1)
    b = StructureTruth("L", p, n, 1.08, surface_areas=np.full(len(p), 0.0025))
    back = load_truth(save_truth(tmp_path / "t.npz", [a, b]))
    assert [s.name for s in back] == ["a", "L"] and back[1].boxes.shape == (0, 7)
    assert back[0].surface_areas is None and np.array_equal(back[0].weights(), np.ones(len(a.surface_points)))
    assert np.array_equal(back[1].surface_points, p) and back[1].surface_areas[0] == 0.0025
    assert load_truth(save_truth(tmp_path / "e.npz", [])) == []


@dataclass
class _Box:
    center: np.ndarray
    size: np.ndarray
    yaw: float = 0.0


@dataclass
class _Samples:
    points: np.ndarray
    normals: np.ndarray
    area: np.ndarray


@dataclass
class _Structure:
    name: str
    boxes: tuple
    volume: float

    def surface_samples(self, spacing):
        p, n = box_surface(self.boxes[0].center, self.boxes[0].size, 0.0, spacing)
        return _Samples(p, n, np.full(len(p), spacing**2))


@dataclass
class _World:
    structures: tuple


def test_truth_from_a_world_shaped_object():
    w = _World((_Structure("s", (_Box(np.array([1.0, 0, 0.5]), np.array([1.0, 1, 1])),), 1.0),))
    (t,) = truth_from_world(w)
    assert t.name == "s" and t.volume == 1.0 and t.boxes.tolist() == [[1, 0, 0.5, 1, 1, 1, 0]]
    assert t.weights().sum() == pytest.approx(6.0)


def test_truth_from_the_pybullet_world_loader():
    from pathlib import Path

    from flie_bt.backends.pybullet.world import load_world

    path = Path(__file__).resolve().parents[1] / "missions" / "worlds" / "single_structure.yaml"
    (t,) = truth_from_world(load_world(path))
    assert t.volume == pytest.approx(2.106) and len(t.boxes) > 1 and t.surface_areas is not None
