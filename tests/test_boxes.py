"""Signed distances to yawed boxes: outside, inside, yawed, and the nearest of several."""

import math

import numpy as np
import pytest

from flie_bt.boxes import box_signed_distances, nearest_box_distance

UNIT = (np.array([0.0, 0.0, 0.5]), np.array([0.5, 0.5, 0.5]), np.array([0.0]))  # a 1 m cube on the ground


def test_outside_a_face_an_edge_and_inside():
    points = [[1.5, 0.0, 0.5], [1.5, 1.5, 0.5], [0.0, 0.0, 0.5], [0.2, 0.0, 0.5]]
    d = box_signed_distances(points, *UNIT)[:, 0]
    np.testing.assert_allclose(d, [1.0, math.sqrt(2.0), -0.5, -0.3])


def test_a_yawed_box_is_measured_along_its_own_axes():
    long_x = (np.array([0.0, 0.0, 0.5]), np.array([1.0, 0.1, 0.5]), np.array([math.pi / 2]))  # along y
    assert box_signed_distances([[0.0, 1.5, 0.5]], *long_x)[0, 0] == pytest.approx(0.5)
    assert box_signed_distances([[1.5, 0.0, 0.5]], *long_x)[0, 0] == pytest.approx(1.4)


def test_the_nearest_of_several_boxes_is_the_row_minimum():
    boxes = np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0], [4.0, 0.0, 0.5, 2.0, 0.2, 1.0, math.pi / 2]])
    points = np.array([[2.0, 0.0, 0.5], [3.5, 0.0, 0.5], [0.0, 0.0, 0.5]])
    all_pairs = box_signed_distances(points, boxes[:, :3], boxes[:, 3:6] / 2, boxes[:, 6])
    np.testing.assert_allclose(nearest_box_distance(points, boxes), all_pairs.min(axis=1))
    np.testing.assert_allclose(nearest_box_distance(points, boxes), [1.5, 0.4, -0.5])
