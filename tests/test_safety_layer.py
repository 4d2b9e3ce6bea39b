"""The safety layer on the scripted backend: references re-routed round what was seen, a reactive stop,
a refused reference, and the status the behaviour gets."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours.flight import GoTo
from flie_bt.platform import BackendError, Reference
from flie_bt.safety import SafeBackend, SafetyMonitor, SafetyParams
from flie_bt.testing import Harness, box, scripted_backend

WALL = box(center=(2.1, 0.0, 1.0), size=(0.2, 3.0, 2.0))  # near face x = 2.0, up to z = 2


def fly_until(layer: SafeBackend, goal: np.ndarray, seconds: float = 60.0) -> None:
    for _ in range(int(seconds / 0.05)):
        layer.advance(0.05)
        if np.linalg.norm(layer.state().position - goal) < 0.02:
            return


def test_a_reference_through_a_seen_wall_is_flown_round_it() -> None:
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True, max_speed=0.6)
    layer = SafeBackend(backend, SafetyParams())
    layer.frame()
    goal = np.array([3.5, 0.0, 1.0])
    layer.set_reference(Reference(goal, 0.0))
    fly_until(layer, goal)
    assert np.linalg.norm(layer.state().position - goal) < 0.02
    assert [event.kind for event in layer.interventions] == ["reroute"]
    assert "blocked by a seen obstacle at (2.05" in layer.interventions[0].message
    assert layer.take_marks() == ["reroute"] and layer.take_marks() == []
    assert backend.min_clearance >= 0.45  # the vehicle's centre against the true wall


def test_a_clear_reference_is_forwarded_unchanged() -> None:
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True)
    layer = SafeBackend(backend, SafetyParams())
    layer.frame()
    reference = Reference(np.array([0.5, 1.0, 1.2]), 0.3)
    layer.set_reference(reference)
    assert backend.references[-1] is reference and layer.interventions == []


def test_the_guard_stops_in_front_of_a_wall_first_seen_a_second_ago() -> None:
    wall = box(center=(3.6, 0.0, 1.0), size=(0.2, 3.0, 2.0))  # near face x = 3.5
    backend = scripted_backend([wall], start=(0, 0, 1), flying=True, max_speed=1.0)
    layer = SafeBackend(backend, SafetyParams())
    layer.set_reference(Reference(np.array([6.0, 0.0, 1.0]), 0.0))  # nothing seen yet: straight
    fly_until(layer, np.full(3, np.inf), seconds=1.0)
    assert layer.interventions == [] and layer.state().velocity[0] > 0.9
    layer.frame()  # the wall, first seen now, 2.5 m ahead at 1 m/s
    seen_at = layer.time()
    fly_until(layer, np.full(3, np.inf), seconds=5.0)
    state = layer.state()
    assert [event.kind for event in layer.interventions] == ["stop"]
    assert layer.interventions[0].time - seen_at <= 1.5
    assert state.safety_block is not None and state.safety_block.startswith("blocked by a seen obstacle at")
    assert np.linalg.norm(state.velocity) < 1e-6  # holding
    assert 3.5 - state.position[0] >= 0.4  # short of the stop distance


def test_a_reference_next_to_a_seen_wall_is_refused_with_the_reason() -> None:
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True)
    layer = SafeBackend(backend, SafetyParams())
    layer.frame()
    sent = len(backend.references)
    with pytest.raises(
        BackendError, match=r"safety: the reference \(1\.80, 0\.00, 1\.00\) is 0\.20 m from"
    ) as refused:
        layer.set_reference(Reference(np.array([1.8, 0.0, 1.0]), 0.0))
    assert len(backend.references) == sent  # nothing flown
    assert refused.value.obstacle[0] == pytest.approx(2.05, abs=0.06)  # the voxel it is too near
    assert refused.value.clearance == pytest.approx(0.55)  # clearance + tracking_margin
    assert [event.kind for event in layer.interventions] == ["refused"]


@pytest.mark.parametrize(("margin", "refused"), [(0.05, True), (0.0, False)])
def test_references_keep_the_tracking_margin_beyond_the_clearance(margin, refused) -> None:
    """0.52 m from the wall's voxels keeps the 0.5 m clearance, but not with the vehicle a few cm off it."""
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True)
    layer = SafeBackend(backend, SafetyParams(tracking_margin=margin))
    layer.frame()
    face = 2.0  # the wall's near face: its voxels' cubes begin at x = 2.0
    reference = Reference(np.array([face - 0.52, 0.0, 1.0]), 0.0)
    if refused:
        with pytest.raises(BackendError, match=r"is 0\.52 m from"):
            layer.set_reference(reference)
    else:
        layer.set_reference(reference)
        assert np.allclose(backend.references[-1].position, reference.position)


def test_the_geofence_still_refuses_a_reference_outside_it() -> None:
    params = SafetyParams(geofence_min=(-1.0, -1.0, 0.0), geofence_max=(1.0, 1.0, 2.0))
    monitor = SafetyMonitor(params)
    layer = SafeBackend(scripted_backend([], start=(0, 0, 1), flying=True), params, monitor)
    with pytest.raises(BackendError, match="outside the fence"):
        layer.set_reference(Reference(np.array([3.0, 0.0, 1.0]), 0.0))
    assert monitor.violation is not None


def test_the_behaviour_that_sent_the_reference_fails_with_the_block() -> None:
    wall = box(center=(3.6, 0.0, 1.0), size=(0.2, 3.0, 2.0))  # not seen when GoTo sends its reference
    layer = SafeBackend(scripted_backend([wall], start=(0, 0, 1), flying=True), SafetyParams())
    harness = Harness(GoTo(position=(6.0, 0.0, 1.0), timeout=0.0), layer)
    assert harness.tick(20) == Status.RUNNING  # 1 s on the way, nothing seen
    layer.frame()  # a frame arrives: the wall 2.5 m ahead
    harness.tick_until(Status.FAILURE, max_ticks=100)
    assert harness.feedback.startswith("safety: blocked by a seen obstacle at (3.55")
    assert layer.min_clearance >= 0.4  # the scripted backend's own record, through the layer


def test_a_landing_onto_something_seen_below_lands_beside_it() -> None:
    backend = scripted_backend([], start=(0, 0, 2.5), flying=True)
    layer = SafeBackend(backend, SafetyParams())
    top = np.array([[x, y, 1.45] for x in (-0.05, 0.05) for y in (-0.05, 0.05)])  # a roof seen from aside
    layer.seen_space.insert_points(np.array([3.0, 0.0, 2.0]), top)
    layer.land()  # the column down is blocked: first to the nearest clear column, at this altitude
    assert layer.interventions[-1].kind == "reroute" and "landing column" in layer.interventions[-1].message
    assert layer.state().flight_state.value == "flying"
    fly_until(layer, np.full(3, np.inf), seconds=15.0)
    state = layer.state()
    assert state.flight_state.value in ("landed", "disarmed")
    assert float(np.hypot(*state.position[:2])) >= 0.5  # beside the roof, the clearance kept


def test_a_landing_with_no_clear_column_near_is_refused() -> None:
    backend = scripted_backend([], start=(0, 0, 2.5), flying=True)
    layer = SafeBackend(backend, SafetyParams())
    span = np.arange(-4.0, 4.01, 0.1)
    roof = np.array([[x, y, 1.45] for x in span for y in span])  # a roof wider than the search
    layer.seen_space.insert_points(np.array([0.0, 0.0, 2.4]), roof)
    with pytest.raises(BackendError, match=r"safety: the landing passes 0\.\d\d m from a seen obstacle"):
        layer.land()
    assert layer.state().flight_state.value == "flying"


def test_a_frame_carries_the_seen_obstacles_near_the_camera() -> None:
    layer = SafeBackend(scripted_backend([WALL], start=(0, 0, 1), flying=True), SafetyParams())
    assert layer._backend.frame().obstacles is None  # a backend's own frame has none
    frame = layer.frame()
    assert frame.obstacles is not None and len(frame.obstacles) > 100
    assert np.all(np.abs(frame.obstacles[:, 0] - 2.05) <= 0.1)  # the wall's face voxels, nothing else
    assert layer.frame() is frame  # the same stamp: not fused again
    assert layer.map_stats.frames == 1


def test_a_reference_too_near_the_ground_is_refused() -> None:
    """The map leaves the ground out (it is what take-off and landing stand on): a reference near it is
    refused on its height. Held-out gen921 sank, step by step, from 0.4 m to the ground."""
    backend = scripted_backend([WALL], start=(0, 0, 1), flying=True)
    layer = SafeBackend(backend, SafetyParams())
    sent = len(backend.references)
    with pytest.raises(BackendError, match=r"is 0\.20 m high, below min_height 0\.30 m"):
        layer.set_reference(Reference(np.array([0.0, 0.5, 0.2]), 0.0))
    assert len(backend.references) == sent and [e.kind for e in layer.interventions] == ["refused"]
    layer.set_reference(Reference(np.array([0.0, 0.5, 0.35]), 0.0))
    assert backend.references[-1].position[2] == pytest.approx(0.35)
