"""The RTI step compiled to C (flie_bt/control/nmpc_codegen.py) against the in-process one: the same
commands from several states and in closed loop, one compile per cache key, and the in-process path
(with a warning) when there is no compiler. Every test uses its own cache directory."""

import ctypes
import logging
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from flie_bt import native
from flie_bt.control import nmpc_codegen
from flie_bt.control.model import discrete_model
from flie_bt.control.nmpc import Nmpc, NmpcParams

P = NmpcParams(horizon=15)  # a shorter horizon than the default: the same code, a quicker test
F = discrete_model(P.dt, P.model)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    path = tmp_path_factory.mktemp("nmpc_cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLIE_BT_CACHE_DIR", str(path))
        mp.delenv("FLIE_BT_CC", raising=False)
        yield path


@pytest.fixture(scope="module")
def pair(cache):
    new = Nmpc(P, solver="rti")
    if new.compiled is None:
        pytest.skip("no working C compiler on this machine")
    return new, Nmpc(P, solver="rti", codegen=False)


STATES = [
    (np.array([0.0, 0.0, 1.5, 0, 0, 0, 0, 0]), np.array([0.4, 0.0, 1.5]), 0.0),
    (np.array([1.0, -0.5, 2.0, 0.3, -0.2, 0.1, 0.05, -0.1]), np.array([0.0, 0.0, 1.0]), 1.0),
    (np.array([-2.0, 1.0, 0.5, -0.6, 0.0, 0.4, 0.3, 0.2]), np.array([1.0, 2.0, 1.5]), -2.5),
]


@pytest.fixture(scope="module")
def converged(cache):
    """The in-process QP solved to 1e-9: what both paths approximate to their 1e-4 tolerances."""
    opts = {"hpipm": {"mode": "robust", "res_g_max": 1e-9, "res_m_max": 1e-9}}
    return Nmpc(P, solver="rti", solver_options=opts)


@pytest.mark.parametrize("state,ref,yaw", STATES)
def test_compiled_step_gives_the_in_process_commands(pair, converged, state, ref, yaw):
    """Closed loop from each state: the compiled step's commands are as close to the converged QP's as
    the in-process step's (closer: it drops the ±1e3 stand-in bounds), the flown paths agree."""
    loops = [*pair, converged]
    for ctrl in loops:
        ctrl.reset()
    xs = [state.copy() for _ in loops]
    worst = np.zeros((3, 3))  # |new - converged|, |old - converged|, |new - old| per input
    worst_p = np.zeros(2)  # |new - converged|, |new - old| in position
    for _ in range(30):
        us = []
        for ctrl, x in zip(loops, xs, strict=True):
            res = ctrl.solve(x, ref, yaw=yaw, yaw_rate=0.2)
            assert res.ok, res.status
            us.append(np.array([res.thrust, res.roll_cmd, res.pitch_cmd]))
        worst = np.maximum(worst, np.abs([us[0] - us[2], us[1] - us[2], us[0] - us[1]]))
        xs = [np.asarray(F(x, u, yaw)).ravel() for x, u in zip(xs, us, strict=True)]
        worst_p = np.maximum(worst_p, [np.abs(xs[0][:3] - xs[i][:3]).max() for i in (2, 1)])
    assert worst[0].max() < 5e-3
    assert worst[0].max() <= worst[1].max() + 1e-4
    assert worst[2].max() < 2e-2
    assert worst_p[0] < 5e-4
    assert worst_p[1] < 3e-3
    assert np.allclose(pair[0].predicted_states, pair[1].predicted_states, atol=5e-3)


def test_first_command_matches_from_a_cold_start(pair):
    new, old = pair
    for state, ref, yaw in STATES:
        new.reset()
        old.reset()
        a, b = new.solve(state, ref, yaw=yaw), old.solve(state, ref, yaw=yaw)
        assert a.status == b.status == "SOLVER_RET_SUCCESS"
        assert a.iterations > 0
        assert math.isclose(a.thrust, b.thrust, abs_tol=5e-3)
        assert math.isclose(a.roll_cmd, b.roll_cmd, abs_tol=1e-3)
        assert math.isclose(a.pitch_cmd, b.pitch_cmd, abs_tol=1e-3)


def test_failures_still_fall_back(pair):
    new, _ = pair
    new.reset()
    assert not new.solve(np.full(8, np.nan), np.zeros(3)).ok
    res = new.solve(STATES[0][0], np.array([np.inf, 0.0, 0.0]))
    assert not res.ok and "hover" in res.status
    huge = np.array([1e300, 0, 1.0, 1e300, 0, 0, 0, 0])  # finite, but the QP's solution is not
    res = new.solve(huge, np.zeros(3))
    assert not res.ok and "NAN" in res.status
    assert new.solve(*STATES[0][:2]).ok  # and recovers from a cold start


def test_cache_hit_does_not_recompile(pair, cache, monkeypatch):
    new, _ = pair
    assert new.compiled.path.parent == cache
    calls = []
    monkeypatch.setattr(native, "_compile", lambda *a: calls.append(a))
    again = Nmpc(P, solver="rti")
    assert calls == []
    assert again.compiled is not None and again.compiled.path == new.compiled.path
    assert [p.name for p in cache.iterdir()] == [new.compiled.path.name]  # no temporary file left


def test_no_compiler_falls_back_in_process_with_one_warning(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("FLIE_BT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("FLIE_BT_CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(nmpc_codegen.FALLBACK, "warned", False)
    with caplog.at_level(logging.WARNING, logger="flie_bt.control.nmpc_codegen"):
        first = Nmpc(P, solver="rti")
        Nmpc(P, solver="rti")
    assert first.compiled is None
    assert len([r for r in caplog.records if "no C compiler" in r.message]) == 1
    assert list(tmp_path.iterdir()) == []
    assert first.solve(*STATES[0][:2]).ok


def test_failing_compiler_falls_back(tmp_path, monkeypatch):
    """A compiler that exists but fails (here: ``false``) leaves no library behind."""
    monkeypatch.setenv("FLIE_BT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("FLIE_BT_CC", "false")
    monkeypatch.setattr(nmpc_codegen.FALLBACK, "warned", True)
    ctrl = Nmpc(P, solver="rti")
    assert ctrl.compiled is None
    assert list(tmp_path.iterdir()) == []
    assert ctrl.solve(*STATES[0][:2]).ok


def test_unloadable_library_falls_back(tmp_path, monkeypatch):
    """A cached file that does not load (truncated, or its hpipm gone) is not fatal either."""
    bad = tmp_path / "rti_bad.so"
    bad.write_bytes(b"not a shared library")
    monkeypatch.setattr(nmpc_codegen, "build", lambda src: bad)
    monkeypatch.setattr(nmpc_codegen.FALLBACK, "warned", True)
    ctrl = Nmpc(P, solver="rti")
    assert ctrl.compiled is None
    assert ctrl.solve(*STATES[0][:2]).ok


def test_concurrent_builds_of_one_key_each_get_a_whole_library(tmp_path, monkeypatch):
    """Campaign workers compiling the same key at once: each compiles to its own temporary file and
    renames it into place, so every caller gets a loadable library and no temporary file is left."""
    monkeypatch.setenv("FLIE_BT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLIE_BT_CC", raising=False)
    src = "int flie_probe(void) { return 42; }\n"
    if nmpc_codegen.build(src) is None:
        pytest.skip("no working C compiler on this machine")
    nmpc_codegen.library_path(src).unlink()
    with ThreadPoolExecutor(4) as pool:
        paths = list(pool.map(nmpc_codegen.build, [src] * 4))
    assert len(set(paths)) == 1 and paths[0] is not None
    assert ctypes.CDLL(str(paths[0])).flie_probe() == 42
    assert [p.name for p in tmp_path.iterdir()] == [paths[0].name]
