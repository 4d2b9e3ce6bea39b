"""Fault injectors: each changes exactly what it should, is seeded, and is a no-op unless listed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flie_bt.faults import (
    FAULT_TYPES,
    BadFrames,
    CameraStall,
    DepthDropout,
    DepthNoise,
    FaultInjector,
    Faults,
    MocapDrift,
    MocapJump,
    MocapNoise,
    NmpcFailure,
    RgbDegrade,
    WindGust,
    faults_from_config,
    reference_table,
)
from flie_bt.trees import MissionErrors, load_mission_text

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def frame(h: int = 60, w: int = 80) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 3.0, (h, w)).astype(np.float32)
    depth[:5] = 0.0  # invalid rows stay invalid
    depth[5:8] = np.nan
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    return depth, rgb


def injector(*faults, seed: int = 0) -> FaultInjector:
    return FaultInjector(Faults(tuple(faults)), run_seed=seed)


def test_no_faults_is_a_no_op():
    inj = FaultInjector()
    depth, rgb = frame()
    d, r, fired = inj.corrupt_frame(depth, rgb, 1.0)
    assert d is depth and r is rgb and not fired
    dp, dyaw = inj.pose_offset(1.0)
    assert not dp.any() and dyaw == 0.0
    assert not inj.wind_force(1.0).any()
    assert not inj.nmpc_fails(1.0) and not inj.camera_stalled(1.0)
    assert inj.events == [] and inj.active(1.0) == []


@pytest.mark.parametrize("cls", list(FAULT_TYPES.values()), ids=list(FAULT_TYPES))
def test_each_fault_at_its_defaults_or_disabled_changes_nothing(cls):
    depth, rgb = frame()
    for params in (cls(), cls(enabled=False, start=0.0, duration=100.0)):
        inj = injector(params)
        for t in (0.0, 1.0, 50.0):
            d, r, fired = inj.corrupt_frame(depth, rgb, t)
            assert d is depth and r is rgb and not fired
            assert not inj.pose_offset(t)[0].any() and inj.pose_offset(t)[1] == 0.0
            assert not inj.wind_force(t).any() and not inj.nmpc_fails(t)
            assert not inj.camera_stalled(t)
        assert not [e for e in inj.events if e.what == "fired"]


def test_depth_noise_perturbs_valid_pixels_only_with_sigma_growing_as_z_squared():
    depth, rgb = frame(200, 200)
    depth[8:] = 2.0
    d, r, fired = injector(DepthNoise(scale=0.01)).corrupt_frame(depth, rgb, 0.0)
    assert fired and r is rgb
    assert np.all(d[:5] == 0) and np.all(np.isnan(d[5:8]))
    assert np.std(d[8:] - 2.0) == pytest.approx(0.01 * 4.0, rel=0.05)
    assert np.array_equal(depth[8:], np.full_like(depth[8:], 2.0))  # the input is not modified


def test_depth_dropout_zeroes_the_given_fraction_and_nothing_else():
    depth, rgb = frame(300, 300)
    d, r, fired = injector(DepthDropout(fraction=0.05)).corrupt_frame(depth, rgb, 0.0)
    changed = ~((d == depth) | (np.isnan(d) & np.isnan(depth)))
    assert fired and r is rgb and np.all(d[changed] == 0)
    valid = np.isfinite(depth) & (depth > 0)
    assert (d[valid] == 0).mean() == pytest.approx(0.05, abs=0.005)


@pytest.mark.parametrize("kind", ["empty", "nan"])
def test_bad_frames_are_whole_frames_and_are_logged(kind):
    depth, rgb = frame()
    inj = injector(BadFrames(probability=1.0, kind=kind))
    d, r, fired = inj.corrupt_frame(depth, rgb, 2.5)
    assert fired and r is rgb and d.shape == depth.shape
    assert np.all(d == 0) if kind == "empty" else np.all(np.isnan(d))
    assert [(e.time, e.what, e.detail) for e in inj.new_events()] == [
        (2.5, "start", ""),
        (2.5, "fired", kind),
    ]
    assert inj.new_events() == []


def test_bad_frames_come_with_their_probability():
    depth, rgb = frame(4, 4)
    inj = injector(BadFrames(probability=0.3, kind="mixed"))
    hits = [inj.corrupt_frame(depth, rgb, t * 0.1)[2] for t in range(2000)]
    assert np.mean(hits) == pytest.approx(0.3, abs=0.04)
    details = {e.detail for e in inj.events if e.what == "fired"}
    assert details == {"empty", "nan"}


def test_rgb_darkness_and_blur_change_the_image_not_the_depth():
    depth, rgb = frame()
    d, dark, fired = injector(RgbDegrade(darkness=0.75)).corrupt_frame(depth, rgb, 0.0)
    assert fired and d is depth and dark.dtype == np.uint8
    assert dark.mean() == pytest.approx(rgb.mean() * 0.25, rel=0.02)
    _, blurred, _ = injector(RgbDegrade(blur=3.0)).corrupt_frame(depth, rgb, 0.0)
    assert (
        blurred.shape == rgb.shape
        and np.diff(blurred.astype(float), axis=1).std() < 0.3 * np.diff(rgb.astype(float), axis=1).std()
    )


def test_a_deferred_rgb_is_corrupted_as_corrupt_frame_corrupts_it():
    """corrupt_frame_deferred: the same depth, fired count and events; its function gives the same RGB."""
    faults = (
        DepthNoise(scale=0.01),
        BadFrames(probability=0.3),
        RgbDegrade(blur=1.0, darkness=0.5, start=0.2),
    )
    eager, deferred = injector(*faults, seed=4), injector(*faults, seed=4)
    for k in range(8):
        depth, rgb = frame()
        t = 0.1 * k
        d1, rgb1, fired1 = eager.corrupt_frame(depth, rgb, t)
        d2, corrupt, fired2 = deferred.corrupt_frame_deferred(depth, t)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_array_equal(rgb1, corrupt(rgb))
        assert fired1 == fired2 and (rgb1 is not rgb) is (t >= 0.2)
    assert eager.events == deferred.events
    assert [i.fired for i in eager.injectors] == [i.fired for i in deferred.injectors]


def test_a_camera_stall_lasts_its_window_and_logs_start_and_end():
    inj = injector(CameraStall(start=10.0, duration=2.0))
    stalled = {t: inj.camera_stalled(t) for t in (9.9, 10.0, 11.9, 12.0)}
    assert stalled == {9.9: False, 10.0: True, 11.9: True, 12.0: False}
    assert [(e.time, e.what) for e in inj.events] == [(10.0, "start"), (12.0, "end")]
    assert inj.active(11.0) == ["camera_stall"] and inj.active(12.0) == []


def test_mocap_drift_grows_at_its_rate_from_its_start():
    inj = injector(MocapDrift(rate=0.1, direction=(0.0, 2.0, 0.0), yaw_rate=6.0, start=30.0))
    assert not inj.pose_offset(29.0)[0].any()
    dp, dyaw = inj.pose_offset(90.0)
    assert np.allclose(dp, [0.0, 0.1, 0.0]) and dyaw == pytest.approx(math.radians(6.0))
    assert np.allclose(inj.pose_offset(150.0)[0], [0.0, 0.2, 0.0])
    held = injector(MocapDrift(rate=0.6, start=0.0, duration=30.0))
    assert np.allclose(held.pose_offset(100.0)[0], [0.3, 0.0, 0.0])  # grew for 30 s, then stays


def test_docs_faults_md_shows_the_current_table():
    page = (Path(__file__).resolve().parents[1] / "docs" / "faults.md").read_text(encoding="utf-8")
    assert reference_table() in page, "docs/faults.md is stale: paste flie_bt.faults.reference_table()"


def test_a_mocap_jump_happens_once_at_its_time_and_stays():
    inj = injector(MocapJump(start=5.0, offset=(0.3, 0.0, -0.1), yaw_deg=10.0))
    assert not inj.pose_offset(4.99)[0].any()
    for t in (5.0, 6.0, 100.0):
        dp, dyaw = inj.pose_offset(t)
        assert np.allclose(dp, [0.3, 0.0, -0.1]) and dyaw == pytest.approx(math.radians(10.0))
    assert [(e.time, e.what) for e in inj.events] == [(5.0, "start"), (5.0, "fired")]


def test_mocap_noise_is_white_with_its_sigma():
    inj = injector(MocapNoise(position=0.02, yaw_deg=1.0))
    samples = [inj.pose_offset(i * 0.05) for i in range(4000)]
    dp = np.array([s[0] for s in samples])
    assert np.allclose(dp.std(axis=0), 0.02, rtol=0.08) and np.allclose(dp.mean(axis=0), 0.0, atol=2e-3)
    assert np.std([s[1] for s in samples]) == pytest.approx(math.radians(1.0), rel=0.08)


def test_a_wind_gust_blows_in_its_window_only():
    inj = injector(WindGust(force=(2.0, -1.0, 0.0), start=20.0, duration=5.0))
    assert not inj.wind_force(19.9).any() and not inj.wind_force(25.0).any()
    assert np.allclose(inj.wind_force(22.0), [2.0, -1.0, 0.0])
    turbulent = injector(WindGust(force=(1.0, 0.0, 0.0), duration=10.0, turbulence=0.5))
    forces = np.array([turbulent.wind_force(t * 0.01) for t in range(1000)])
    assert forces[:, 0].mean() == pytest.approx(1.0, abs=0.05) and forces.std(axis=0) == pytest.approx(
        [0.5] * 3, rel=0.1
    )


def test_nmpc_failures_come_with_their_fraction():
    inj = injector(NmpcFailure(fraction=0.2))
    fails = [inj.nmpc_fails(t * 0.05) for t in range(5000)]
    assert np.mean(fails) == pytest.approx(0.2, abs=0.02)
    assert sum(e.what == "fired" for e in inj.events) == sum(fails)
    assert all(injector(NmpcFailure(fraction=1.0)).nmpc_fails(t) for t in (0.0, 1.0))


def test_injectors_are_seeded():
    faults = (DepthDropout(fraction=0.1), MocapNoise(position=0.01), NmpcFailure(fraction=0.5))
    runs = []
    for seed in (3, 3, 4):
        inj = injector(*faults, seed=seed)
        depth, rgb = frame()
        d, _, _ = inj.corrupt_frame(depth, rgb, 0.0)
        runs.append((d, inj.pose_offset(0.0)[0], [inj.nmpc_fails(t) for t in range(50)]))
    assert np.array_equal(runs[0][0], runs[1][0], equal_nan=True) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]
    assert not np.array_equal(runs[0][0], runs[2][0], equal_nan=True)
    own = [injector(DepthDropout(fraction=0.1, seed=9), seed=s) for s in (1, 2)]  # an explicit seed wins
    outs = [i.corrupt_frame(*frame(), 0.0)[0] for i in own]
    assert np.array_equal(outs[0], outs[1], equal_nan=True)


def test_the_faults_section_is_checked_and_builds_the_faults():
    base = (MISSIONS / "single_structure.yaml").read_text(encoding="utf-8")
    text = base + (
        "\nfaults:\n  seed: 5\n  depth_dropout: {fraction: 0.05}\n  mocap_drift: {rate: 0.1, start: 10}\n"
        "  wind_gust: {force: [3, 0, 0], start: 40, duration: 2}\n  nmpc_failure: {enabled: false}\n"
    )
    mission = load_mission_text(text, "f.yaml", base_dir=MISSIONS)
    faults = faults_from_config(mission.faults, run_seed=0)
    assert [type(f) for f in faults.entries] == [DepthDropout, MocapDrift, WindGust, NmpcFailure]
    assert faults.get("wind_gust").force == (3.0, 0.0, 0.0) and faults.get("mocap_drift").start == 10.0
    assert FaultInjector(faults).active(41.0) == ["depth_dropout", "mocap_drift", "wind_gust"]
    with pytest.raises(MissionErrors) as info:
        load_mission_text(base + "\nfaults:\n  mocap_drfit: {rate: 0.1}\n", "g.yaml", base_dir=MISSIONS)
    (error,) = info.value.errors
    assert error.suggestion == "mocap_drift" and error.line == base.count("\n") + 3
    assert faults_from_config(None) == Faults() and not Faults().enabled


def test_telemetry_marks_continuous_faults_while_active_and_discrete_ones_when_they_fire():
    inj = injector(
        MocapDrift(rate=0.1, start=10.0),
        BadFrames(probability=1.0, start=20.0, duration=1.0),
        WindGust(force=(1.0, 0.0, 0.0), start=30.0, duration=2.0),
        DepthDropout(fraction=0.0),  # listed, but changes nothing
    )
    depth, rgb = frame(4, 4)
    assert inj.marks(5.0) == []
    assert inj.marks(15.0) == ["mocap_drift"]
    inj.corrupt_frame(depth, rgb, 20.5)
    assert inj.marks(20.5) == ["mocap_drift", "bad_frames"]
    assert inj.marks(20.6) == ["mocap_drift"]  # no new bad frame since
    assert inj.marks(31.0) == ["mocap_drift", "wind_gust"]
