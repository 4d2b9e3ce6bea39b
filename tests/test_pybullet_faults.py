"""Faults injected into the PyBullet backend's loop: each one reaches the part of the vehicle it models."""

import numpy as np
import pytest

from flie_bt.backends.pybullet import CameraParams, PybulletBackend, world_from_text
from flie_bt.faults import CameraStall, Faults, MocapDrift, NmpcFailure, WindGust
from flie_bt.platform import Reference

WORLD = world_from_text(
    """
start: {position: [0, 0], yaw_deg: 0}
ground: {texture: false}
structures:
  - name: block
    blocks:
      - {center: [2.5, 0, 0.75], size: [1.0, 1.0, 1.5]}
"""
)
SMALL_CAMERA = CameraParams(width=106, height=60)


def hovering(*faults, seconds=4.0):
    """A backend with ``faults``, hovering at 1 m after ``seconds`` of take-off."""
    backend = PybulletBackend(WORLD, camera=SMALL_CAMERA, seed=1, faults=Faults(tuple(faults)))
    backend.arm()
    backend.takeoff(1.0)
    for _ in range(round(seconds / 0.05)):
        backend.advance(0.05)
    backend.set_reference(Reference(np.array([0.0, 0.0, 1.0]), 0.0))
    return backend


def advance(backend, seconds):
    for _ in range(round(seconds / 0.05)):
        backend.advance(0.05)


def test_no_faults_keep_estimate_and_truth_together():
    backend = hovering()
    advance(backend, 2.0)
    # the estimate is sampled once per control step, the truth every physics step: only that apart
    np.testing.assert_allclose(backend.state().position, backend.true_state().position, atol=1e-3)
    assert backend.stats.nmpc_failures == 0
    backend.close()


def test_a_gust_pushes_the_vehicle_along_the_force():
    backend = hovering(WindGust(force=(3.0, 0.0, 0.0), start=4.0, duration=1.0))
    before = backend.true_state().position.copy()
    advance(backend, 1.0)
    moved = backend.true_state().position - before
    assert moved[0] > 0.1  # pushed downwind while the controller fights it
    assert abs(moved[1]) < 0.05
    assert any(e.fault == "wind_gust" for e in backend.fault_injector.events)
    backend.close()


def test_drift_moves_the_estimate_not_the_vehicle():
    backend = hovering(MocapDrift(rate=3.0, direction=(1.0, 0.0, 0.0), start=4.0))
    advance(backend, 8.0)
    error = backend.state().position - backend.true_state().position
    assert error[0] == pytest.approx(0.4, abs=0.03)  # 3 m/min for 8 s
    # the controller holds the *estimate* at the reference, so the true vehicle has moved the other way
    assert backend.true_state().position[0] == pytest.approx(-0.4, abs=0.08)
    backend.close()


def test_a_stalled_camera_hands_out_its_last_frame_again():
    backend = hovering(CameraStall(start=4.5, duration=2.0))
    first = backend.frame()
    assert first is not None
    advance(backend, 1.0)  # now inside the stall
    assert backend.frame() is first
    advance(backend, 2.0)  # the stall is over
    fresh = backend.frame()
    assert fresh is not first and fresh.stamp > first.stamp
    backend.close()


def test_injected_nmpc_failures_fly_the_safe_command_and_are_counted():
    backend = hovering(NmpcFailure(fraction=0.5, start=4.0))
    before = backend.stats.nmpc_failures
    statuses = []
    for _ in range(60):  # 3 s: one control step (20 Hz) per advance
        backend.advance(0.05)
        statuses.append((backend.last_nmpc.ok, backend.last_nmpc.status))
    failed = [status for ok, status in statuses if not ok]
    assert backend.stats.nmpc_failures - before == len(failed)  # every failure counted
    assert 15 <= len(failed) <= 45  # about half of the 60 solves (binomial, n = 60, p = 0.5)
    assert all("injected failure" in status for status in failed)  # the injector, not the solver
    assert abs(backend.true_state().position[2] - 1.0) < 0.3  # still flying near the reference
    backend.close()


def test_a_controller_that_fails_for_good_holds_position_and_reports_since_when():
    backend = hovering()
    backend.set_reference(Reference(np.array([-3.0, 0.0, 1.0]), 0.0))
    advance(backend, 2.0)  # flying away from the block at the governor's speed
    assert backend.true_state().velocity[0] < -0.3 and backend.state().controller_failing_since is None
    backend.fault_injector = type(backend.fault_injector)(
        Faults((NmpcFailure(fraction=1.0, start=backend.time()),)), run_seed=1
    )
    failed_at = backend.time()
    backend.set_reference(Reference(backend.state().position.copy(), 0.0))  # hold here
    held = backend.state().position.copy()
    advance(backend, 6.0)
    state = backend.state()
    assert state.controller_failing_since == pytest.approx(failed_at, abs=0.06)
    assert "position hold" in backend.stats.last_nmpc_status
    # the PD hold stops the vehicle and brings it back; level hover would have coasted on 0.1/s drag
    assert np.linalg.norm(backend.true_state().position - held) < 0.1
    assert np.linalg.norm(backend.true_state().velocity) < 0.05
    backend.close()
