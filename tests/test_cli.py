"""The flie-bt command as a user runs it (subprocesses) and its backend factories."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))

from flie_bt import mission_run  # noqa: E402
from flie_bt.config import backends  # noqa: E402


def flie_bt(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, PY_TREES_DISABLE_COLORS="1", PYTHONPATH=str(DATA))
    return subprocess.run(
        [sys.executable, "-m", "flie_bt", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("command", [[], ["validate"], ["tree"], ["run"], ["report"], ["behaviours"]])
def test_help_on_every_command(command):
    result = flie_bt(*command, "--help")
    assert result.returncode == 0
    assert "usage: flie-bt" in result.stdout


def test_no_command_is_a_usage_error():
    assert flie_bt().returncode == 2


def test_validate_the_shipped_mission():
    result = flie_bt("validate", "missions/single_structure.yaml")
    assert result.returncode == 0, result.stderr
    assert "missions/single_structure.yaml: valid" in result.stdout


def test_validate_reports_located_errors_and_exits_2():
    result = flie_bt("validate", "missions/single_structure.yaml", "tests/data/bad/several_errors.yaml")
    assert result.returncode == 2
    err = result.stderr
    assert "tests/data/bad/several_errors.yaml:5:19: error: tree.sequence.children[0].Inspect.d_safty:" in err
    assert "did you mean 'd_safety'?" in err
    assert "did you mean 'ExploreE2'?" in err
    assert "tests/data/bad/several_errors.yaml: 3 errors" in err
    assert "missions/single_structure.yaml: valid" in result.stdout  # the good file is still checked


def test_validate_quiet_prints_nothing_for_a_valid_file():
    result = flie_bt("validate", "-q", "missions/single_structure.yaml")
    assert (result.returncode, result.stdout) == (0, "")


def test_tree_prints_the_flie_tree_in_ascii():
    result = flie_bt("tree", "missions/single_structure.yaml")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for name in (
        "SingleStructure",
        "GatherPose",
        "TakeOff",
        "FLIE",
        "Inspection",
        "SceneRecog",
        "Inspect",
        "ExploreE1",
        "ExploreE2",
        "ExploreE3",
        "Approach",
        "Land",
    ):
        assert name in out
    assert "{-} Mission" in out and "--> Inspect" in out and "{o} Exploration" in out
    assert out.isascii()


@pytest.mark.parametrize(("fmt", "marker"), [("unicode", "-->"), ("dot", "digraph")])
def test_tree_formats(fmt, marker):
    result = flie_bt("tree", "missions/single_structure.yaml", "--format", fmt)
    assert result.returncode == 0 and marker in result.stdout


def test_tree_of_a_bad_file_exits_2():
    result = flie_bt("tree", "tests/data/bad/unknown_behaviour.yaml")
    assert result.returncode == 2 and "did you mean 'ExploreE2'?" in result.stderr


def test_run_a_complete_mission(tmp_path):
    result = flie_bt("run", "tests/data/run_ok.yaml", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "tests/data/run_ok.yaml: complete (SUCCESS)" in out
    assert "--> TakeOff [*] -- climbing" in out  # the tree with statuses, on every change
    assert "--> TakeOff [o] -- at altitude" in out
    assert "--> Land [o]" in out and "{-} Mission [o]" in out
    log = (tmp_path / "tree.log").read_text()
    snapshots = log.count("--- t=")
    assert 3 <= snapshots < 46  # only when a status changes, not every tick
    assert "| SUCCESS | Land" in log


def test_run_with_display_none_prints_only_the_summary(tmp_path):
    result = flie_bt(
        "run", "tests/data/run_ok.yaml", "--display", "none", "--out", str(tmp_path), "--no-plots"
    )
    assert result.returncode == 0
    assert result.stdout.splitlines()[-1].startswith("tests/data/run_ok.yaml: complete")
    assert "[o]" not in result.stdout


def test_run_a_failing_mission_exits_1(tmp_path):
    result = flie_bt("run", "tests/data/run_fail.yaml", "--out", str(tmp_path / "run"), "--no-plots")
    assert result.returncode == 1, result.stderr
    assert "--> Broken [x]" in result.stdout
    assert "failed (FAILURE)" in result.stdout
    assert '"outcome": "failed"' in (tmp_path / "run" / "summary.json").read_text()


def test_run_a_bad_file_exits_2():
    assert flie_bt("run", "tests/data/bad/unknown_parameter.yaml").returncode == 2


def test_run_an_unavailable_backend_says_so_and_exits_2(tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text("backend: {type: 'no_such_pkg_xyz:make'}\ntree: Success\n")
    result = flie_bt("run", str(mission), "--out", str(tmp_path / "run"))
    assert result.returncode == 2
    assert "backend 'no_such_pkg_xyz:make' is not available: ModuleNotFoundError" in result.stderr
    assert not (tmp_path / "run").exists()  # nothing recorded for a run that never started


def test_behaviours_lists_the_registry():
    result = flie_bt("behaviours", "Inspect")
    assert result.returncode == 0
    assert "d_safety: float in [0.2, 20] m (default 1.0)" in result.stdout
    listing = flie_bt("behaviours").stdout
    for name in ("ExploreE3", "GatherPose", "TickCounter", "Success"):
        assert name in listing


def test_ctrl_c_on_a_running_mission(tmp_path):
    import signal
    import time

    mission = tmp_path / "forever.yaml"
    mission.write_text(
        "backend: {type: scripted, tick_period: 0.05}\n"
        "tree: {sequence: [{toy_behaviours:Climb: {name: TakeOff}}, {Running: {name: Forever}}]}\n"
    )
    env = dict(os.environ, PY_TREES_DISABLE_COLORS="1", PYTHONPATH=str(DATA))
    proc = subprocess.Popen(
        [sys.executable, "-m", "flie_bt", "run", str(mission), "--realtime", "--out", str(tmp_path / "run")],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    log = tmp_path / "run" / "tree.log"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and "Forever [*]" not in (log.read_text() if log.exists() else ""):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert "interrupted" in err and "landed" in err
    assert "interrupted" in out.splitlines()[-1]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["telemetry_rows"] > 0


# ---------------------------------------------------------------------------------------- in-process
def test_a_backend_that_fails_to_import_is_named(monkeypatch):
    def broken(config):
        raise ImportError("No module named 'pybullet'")

    monkeypatch.setitem(sys.modules, "flie_bt.backends.pybullet", None)  # its package cannot be imported
    config = mission_run.BackendConfig(type="pybullet", options={}, vehicle={}, camera={}, base_dir=ROOT)
    with pytest.raises(
        mission_run.BackendUnavailableError, match="backend 'pybullet' is not available: ModuleNotF"
    ):
        mission_run.make_backend(config)
    schema = backends.BackendSchema(None)
    monkeypatch.setitem(
        backends._registered, "pybullet", backends.BackendType("pybullet", lambda: schema, broken)
    )
    with pytest.raises(
        mission_run.BackendUnavailableError, match="backend 'pybullet' is not available: ImportError"
    ):
        mission_run.make_backend(config)
