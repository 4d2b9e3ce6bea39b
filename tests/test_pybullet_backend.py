"""The PyBullet backend through the Backend protocol: take-off, references, frames, collisions, landing,
and building it from a mission's ``backend`` section."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from flie_bt.backends.pybullet import (
    CameraParams,
    PoseNoiseParams,
    PybulletBackend,
    SimulationParams,
    make_backend,
    world_from_text,
)
from flie_bt.backends.pybullet import backend as pybullet_backend
from flie_bt.config.errors import MissionErrors
from flie_bt.platform import Backend, BackendError, FlightState, Reference

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SMALL_CAMERA = CameraParams(width=212, height=120)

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


def fly(backend, seconds, until=None):
    for _ in range(round(seconds / 0.05)):
        backend.advance(0.05)
        if until is not None and until(backend):
            break


@pytest.fixture(params=("numpy", "pybullet"))
def backend(request):
    """Both physics paths: the numpy integrator (PyBullet near surfaces) and PyBullet every step."""
    b = PybulletBackend(WORLD, sim=SimulationParams(physics=request.param), camera=SMALL_CAMERA, seed=1)
    yield b
    b.close()


def test_it_is_a_backend(backend):
    assert isinstance(backend, Backend)
    assert backend.state().flight_state is FlightState.DISARMED
    assert backend.time() == 0.0


def test_takeoff_reaches_flying_at_altitude(backend):
    backend.arm()
    assert backend.state().flight_state is FlightState.LANDED
    backend.takeoff(1.0)
    assert backend.state().flight_state is FlightState.TAKING_OFF
    fly(backend, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    s = backend.state()
    assert s.flight_state is FlightState.FLYING
    assert s.position[2] == pytest.approx(1.0, abs=0.1)
    assert np.linalg.norm(s.position[:2]) < 0.02
    fly(backend, 2.0)
    assert backend.state().position[2] == pytest.approx(1.0, abs=0.02)
    assert backend.stats.nmpc_failures == 0
    assert backend.last_nmpc is not None and backend.last_nmpc.ok


def test_set_reference_reaches_the_pose_and_lands(backend):
    backend.arm()
    backend.takeoff(1.0)
    fly(backend, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    goal = Reference(np.array([-1.0, 1.0, 1.3]), math.pi / 2)
    backend.set_reference(goal)
    fly(backend, 12.0)
    s = backend.state()
    assert np.linalg.norm(s.position - goal.position) < 0.03
    assert abs(math.remainder(s.yaw - goal.yaw, 2 * math.pi)) < 0.03
    assert np.linalg.norm(s.velocity) < 0.05
    backend.land()
    fly(backend, 8.0, until=lambda b: b.state().flight_state is FlightState.LANDED)
    assert backend.state().flight_state is FlightState.LANDED
    assert backend.true_state().position[2] < 0.1
    assert backend.failure is None


def test_flying_into_the_structure_fails_and_says_so(backend):
    backend.arm()
    backend.takeoff(0.8)
    fly(backend, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    backend.set_reference(Reference(np.array([3.0, 0.0, 0.8]), 0.0))
    fly(backend, 10.0, until=lambda b: b.state().flight_state is FlightState.FAILED)
    assert backend.state().flight_state is FlightState.FAILED
    assert "collision with structure 'block'" in backend.failure
    backend.set_reference(Reference(np.zeros(3), 0.0))  # ignored, never raises mid-mission
    with pytest.raises(BackendError):
        backend.arm()


def test_misuse_is_refused(backend):
    with pytest.raises(BackendError, match="arm"):
        backend.takeoff(1.0)
    backend.arm()
    with pytest.raises(BackendError, match="take off first"):
        backend.set_reference(Reference(np.zeros(3), 0.0))
    with pytest.raises(BackendError):
        backend.advance(-1.0)


def test_frame_is_rendered_on_demand_at_the_camera_pose(backend):
    backend.arm()
    backend.takeoff(0.75)
    fly(backend, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    fly(backend, 1.0)
    assert backend.stats.frames == 0  # nothing rendered until asked
    frame = backend.frame()
    assert backend.frame() is frame  # cached while time stands still
    assert frame.depth.shape == (120, 212) and frame.rgb.shape == (120, 212, 3)
    assert frame.stamp == pytest.approx(backend.time())
    # The block's face is at x = 2.0; the camera sits 0.12 m ahead of the body centre.
    centre = float(np.median(frame.depth[50:70, 96:116]))  # a patch: one pixel has σ ≈ 2 cm
    expected = 2.0 - backend.true_state().position[0] - 0.12
    assert centre == pytest.approx(expected, abs=0.03)
    np.testing.assert_allclose(frame.T_world_optical[:3, 2], [1, 0, 0], atol=0.02)  # looks along +x
    backend.advance(0.05)
    assert backend.frame() is not frame


def test_drift_moves_the_estimate_and_the_frame_pose_but_not_the_vehicle():
    drift = PoseNoiseParams(drift_velocity=(0.05, 0.0, 0.0))
    b = PybulletBackend(WORLD, camera=SMALL_CAMERA, pose=drift, seed=1)
    try:
        b.arm()
        b.takeoff(1.0)
        fly(b, 6.0, until=lambda x: x.state().flight_state is FlightState.FLYING)
        b.set_reference(Reference(b.state().position.copy(), 0.0))
        fly(b, 4.0)
        est, truth = b.state(), b.true_state()
        offset = est.position - truth.position
        assert offset[0] == pytest.approx(0.05 * b.time(), abs=0.01)
        # The controller holds the *estimate* at the reference, so the vehicle itself has slid back.
        assert truth.position[0] < -0.15
        frame = b.frame()
        np.testing.assert_allclose(frame.T_world_optical[0, 3], est.position[0] + 0.12, atol=0.01)
    finally:
        b.close()


def test_runs_are_repeatable_for_a_seed():
    noisy = PoseNoiseParams(position_noise=0.01)
    runs = []
    for _ in range(2):
        b = PybulletBackend(WORLD, camera=SMALL_CAMERA, pose=noisy, seed=4)
        b.arm()
        b.takeoff(1.0)
        fly(b, 3.0)
        runs.append((b.true_state().position, b.frame().depth))
        b.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_make_backend_from_a_mission_section():
    config = {
        "name": "pybullet",
        "world": "worlds/single_structure.yaml",
        "max_speed": 0.5,
        "camera": {"width": 212, "height": 120, "mount_translation": [0.1, 0.0, 0.0]},
        "vehicle": {"mass": 1.4},
        "pose": {"drift_velocity": [0.001, 0.0, 0.0]},
    }
    b = make_backend(config, MISSIONS, seed=2)
    try:
        assert b.sim.max_speed == 0.5
        assert b.camera.params.mount_translation == (0.1, 0.0, 0.0)
        assert b.vehicle.params.mass == 1.4
        assert b.world.name == "single_structure"
        s = b.state()
        assert s.yaw == pytest.approx(math.pi) and np.allclose(s.position[:2], 0.0)
    finally:
        b.close()


def test_make_backend_names_bad_keys():
    with pytest.raises(MissionErrors) as info:
        make_backend(
            {"world": "worlds/single_structure.yaml", "max_sped": 1, "camera": {"widht": 100, "noise": "x"}},
            MISSIONS,
        )
    text = str(info.value)
    assert "backend.max_sped: unknown key 'max_sped'" in text and "did you mean 'max_speed'?" in text
    assert "backend.camera.widht" in text and "did you mean 'width'?" in text
    assert "backend.camera.noise: expected a number" in text
    with pytest.raises(MissionErrors, match="world file not found"):
        make_backend({"world": "nowhere.yaml"}, MISSIONS)
    with pytest.raises(MissionErrors, match="missing world file"):
        make_backend({}, MISSIONS)


def _depth(renderer: str) -> tuple[str, np.ndarray]:
    b = PybulletBackend(
        WORLD, sim=SimulationParams(renderer=renderer), camera=CameraParams(212, 120, noise=0.0)
    )
    try:
        b.vehicle.reset(np.array([0.5, 0.0, 0.75]), 0.0)
        b.advance(1 / 240)
        return b.renderer, b.frame().depth
    finally:
        b.close()


def test_egl_renderer_gives_the_same_depth_as_tinyrenderer():
    """The EGL plugin renders the same geometry as TinyRenderer (CI installs Mesa's EGL: libegl1)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        renderer, egl = _depth("egl")
    if renderer != "egl":
        assert any("EGL" in str(w.message) for w in caught)
        pytest.skip(
            "PyBullet's EGL plugin did not load: `apt-get install libegl1 libgl1-mesa-dri` enables this"
        )
    _, tiny = _depth("tiny")
    valid = (tiny > 0) & (egl > 0)
    assert np.mean((tiny > 0) == (egl > 0)) > 0.98  # same silhouettes
    assert valid.mean() > 0.5
    np.testing.assert_allclose(egl[valid], tiny[valid], atol=0.01)


def test_without_the_egl_plugin_the_backend_warns_and_uses_tinyrenderer(monkeypatch):
    monkeypatch.setattr(pybullet_backend.importlib.util, "find_spec", lambda name: None)
    with pytest.warns(UserWarning, match="EGL renderer is not available here; using TinyRenderer"):
        renderer, depth = _depth("egl")
    assert renderer == "tiny" and (depth > 0).mean() > 0.5


def test_a_near_miss_is_not_a_collision(backend):
    """Hovering 1 cm from a face is not a collision; 5 mm into it is."""
    backend.arm()
    backend.takeoff(0.75)
    fly(backend, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    half = backend.vehicle.params.body_size[0] / 2
    backend.vehicle.reset(np.array([2.0 - half - 0.01, 0.0, 0.75]), 0.0)
    backend.advance(1 / 240)
    assert backend.failure is None
    backend.vehicle.reset(np.array([2.0 - half + 0.005, 0.0, 0.75]), 0.0)
    backend.advance(1 / 240)
    assert backend.state().flight_state is FlightState.FAILED


def test_gui_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(BackendError, match="display"):
        PybulletBackend(WORLD, sim=SimulationParams(gui=True))


def _depth_without_rgb(depth_source: str) -> tuple[object, np.ndarray]:
    camera = CameraParams(212, 120, noise=0.0, rgb=False, depth_source=depth_source)
    b = PybulletBackend(WORLD, camera=camera)
    try:
        b.vehicle.reset(np.array([0.5, 0.0, 0.75]), 0.0)
        b.advance(1 / 240)
        frame = b.frame()
        assert frame.rgb is None
        return b.camera.geometry, frame.depth
    finally:
        b.close()


def test_frames_without_rgb_ray_cast_the_worlds_boxes_unless_told_to_rasterise():
    """``camera: {rgb: false}``: depth from the world's geometry; ``depth_source: raster``: the old path."""
    geometry, cast = _depth_without_rgb("geometry")
    none, raster = _depth_without_rgb("raster")
    assert geometry is not None and none is None
    valid = (raster > 0) | (cast > 0)
    assert valid.mean() > 0.5 and np.mean(np.abs(cast - raster)[valid] > 1e-3) < 0.02  # edges only
    with pytest.raises(BackendError, match="depth_source"):
        PybulletBackend(WORLD, camera=CameraParams(212, 120, depth_source="sonar"))


def _flying_pair(faults=()):
    """Two backends flown alike: RGB deferred (``depth_source: geometry``) and rasterised with the depth."""
    from flie_bt.faults import Faults

    pair = [
        PybulletBackend(WORLD, camera=CameraParams(212, 120, depth_source=s), seed=1, faults=Faults(faults))
        for s in ("geometry", "raster")
    ]
    for b in pair:
        b.arm()
        b.takeoff(0.75)
        fly(b, 6.0, until=lambda b: b.state().flight_state is FlightState.FLYING)
    return pair


@pytest.mark.parametrize("degrade", [False, True])
def test_a_deferred_rgb_is_the_image_the_raster_pass_gives_at_capture(degrade):
    """Rendered on first read, in the capture's step or after the vehicle flew on (its box then in the
    old view), the image is the one-pass raster's at capture, faults included; physics is untouched."""
    from flie_bt.faults import RgbDegrade

    deferred, eager = _flying_pair((RgbDegrade(blur=1.5, darkness=0.4),) if degrade else ())
    try:
        late, now = deferred.frame(), eager.frame()
        assert late.has_rgb and late.rendered_rgb is None and deferred.stats.rgb_frames == 0
        assert eager.stats.rgb_frames == 1 and now.rendered_rgb is now.rgb
        for b in (deferred, eager):  # on towards the block: the old view now holds the vehicle's box
            b.set_reference(Reference(b.state().position + np.array([0.6, 0.0, 0.0]), 0.0))
            fly(b, 3.0)
        assert deferred.true_state().position[0] > late.T_world_optical[0, 3] + 0.3
        np.testing.assert_array_equal(late.rgb, now.rgb)  # rendered now, as it was at capture
        assert deferred.stats.rgb_frames == 1 and late.rendered_rgb is late.rgb  # once
        same = deferred.frame()
        np.testing.assert_array_equal(same.rgb, eager.frame().rgb)  # in the capture's step
        fly(deferred, 1.0)
        fly(eager, 1.0)
        truth = [b.true_state() for b in (deferred, eager)]
        np.testing.assert_array_equal(truth[0].position, truth[1].position)  # the late pass left no trace
        np.testing.assert_array_equal(truth[0].velocity, truth[1].velocity)
        assert bool(late.rgb.max() <= 0.6 * 255) is degrade  # darkened by 0.4 (the fault at capture)
        seen_now = deferred.camera.colour(late.T_world_optical)  # the box is in that view now
        assert np.mean(np.any(seen_now != eager.camera.colour(late.T_world_optical), axis=2)) == 0.0
        assert np.mean(np.abs(seen_now.astype(int) - late.rgb).max(axis=2) > 40) > 0.05
    finally:
        for b in (deferred, eager):
            b.close()


def test_a_deferred_rgb_read_after_close_is_a_clear_error():
    b = PybulletBackend(WORLD, camera=SMALL_CAMERA, seed=1)
    frame = b.frame()
    b.close()
    with pytest.raises(BackendError, match="closed"):
        _ = frame.rgb


def _flight(physics: str) -> tuple[PybulletBackend, list[np.ndarray]]:
    """Sit 1 s, take off, fly a leg and land; the true position every 0.5 s."""
    b = PybulletBackend(WORLD, sim=SimulationParams(physics=physics), camera=SMALL_CAMERA, seed=1)
    track = []

    def fly_logging(seconds):
        for k in range(round(seconds / 0.05)):
            b.advance(0.05)
            if k % 10 == 9:
                track.append(b.true_state().position)

    b.arm()
    fly_logging(1.0)
    b.takeoff(1.0)
    fly_logging(8.0)
    b.set_reference(Reference(np.array([0.5, -1.0, 1.2]), 1.0))
    fly_logging(8.0)
    b.land()
    fly_logging(8.0)
    return b, track


def test_numpy_physics_flies_the_same_flight_as_pybullet_stepping():
    """The numpy integrator is PyBullet's scheme: the same flight, from the ground back to the ground,
    with PyBullet stepping only near the ground (sitting, lifting off, touching down)."""
    runs = {}
    for physics in ("pybullet", "numpy"):
        b, track = _flight(physics)
        try:
            assert b.state().flight_state is FlightState.LANDED and b.failure is None
            runs[physics] = (np.array(track), b.stats.pybullet_steps, b.stats.physics_steps)
        finally:
            b.close()
    bullet, bullet_steps, steps = runs["pybullet"]
    numpy_, numpy_bullet_steps, numpy_steps = runs["numpy"]
    assert bullet_steps == steps == numpy_steps
    assert SimulationParams().physics_rate < numpy_bullet_steps < 0.3 * steps  # the ground, then free flight
    half_height = pybullet_backend.VehicleParams().body_size[2] / 2
    assert bullet[1, 2] == pytest.approx(half_height, abs=2e-3)  # sitting on the ground before take-off
    np.testing.assert_allclose(numpy_, bullet, atol=1e-6)


def test_an_unknown_physics_is_refused():
    with pytest.raises(BackendError, match="physics"):
        PybulletBackend(WORLD, sim=SimulationParams(physics="ode"))
