"""The emulated motion-capture pose: exact by default, seeded noise, drift that grows as configured."""

import numpy as np
import pytest

from flie_bt.backends.pybullet.pose import PoseNoiseParams, PoseSource


def test_default_pose_is_the_truth():
    src = PoseSource()
    assert not src.params.enabled
    src.advance(10.0)
    pos, yaw, vel = src.estimate(np.array([1.0, 2.0, 3.0]), 0.5, np.array([0.1, 0.0, 0.0]))
    np.testing.assert_array_equal(pos, [1.0, 2.0, 3.0])
    assert yaw == 0.5
    np.testing.assert_array_equal(vel, [0.1, 0.0, 0.0])


def test_constant_drift_grows_linearly_and_shows_in_the_velocity():
    src = PoseSource(PoseNoiseParams(drift_velocity=(0.01, -0.02, 0.0), drift_yaw_rate=0.001))
    for _ in range(100):
        src.advance(0.1)
    pos, yaw, vel = src.estimate(np.zeros(3), 0.0, np.zeros(3))
    np.testing.assert_allclose(pos, [0.1, -0.2, 0.0])
    assert yaw == pytest.approx(0.01)
    np.testing.assert_allclose(vel, [0.01, -0.02, 0.0])


def test_noise_and_random_walk_are_seeded_and_sized():
    prm = PoseNoiseParams(position_noise=0.01, random_walk=0.005)
    a, b = PoseSource(prm, seed=3), PoseSource(prm, seed=3)
    samples_a, samples_b = [], []
    for _ in range(2000):
        a.advance(0.05)
        b.advance(0.05)
        samples_a.append(a.estimate(np.zeros(3), 0.0, np.zeros(3))[0] - a.bias)
        samples_b.append(b.estimate(np.zeros(3), 0.0, np.zeros(3))[0] - b.bias)
    np.testing.assert_array_equal(samples_a, samples_b)
    assert np.std(samples_a) == pytest.approx(0.01, rel=0.1)
    # random walk: after 100 s the bias has spread by about 0.005 * sqrt(100) = 0.05 m per axis
    assert 0.0 < np.linalg.norm(a.bias) < 0.3
