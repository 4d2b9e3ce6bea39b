"""tests/no_skips.py: with FLIE_BT_NO_SKIPS=1 a skipped test fails the run and is named; without, a skip
is a skip. Run in a child pytest on a file of one passing and one skipping test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def _child(tmp_path: Path, no_skips: bool) -> subprocess.CompletedProcess[str]:
    (tmp_path / "test_some.py").write_text(
        "import pytest\n\ndef test_runs():\n    pass\n\n"
        "def test_needs_hardware():\n    pytest.skip('no such library here')\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "FLIE_BT_NO_SKIPS"}
    if no_skips:
        env["FLIE_BT_NO_SKIPS"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no_skips", "-p", "no:cacheprovider", "-rs", "test_some.py"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120,
    )  # fmt: skip


def test_on_ci_a_skipped_test_fails_the_run_and_is_named(tmp_path: Path) -> None:
    result = _child(tmp_path, no_skips=True)
    assert result.returncode == pytest.ExitCode.TESTS_FAILED, result.stdout
    assert "1 test(s) skipped on a machine that should run them all" in result.stdout
    assert "test_some.py::test_needs_hardware: Skipped: no such library here" in result.stdout


def test_elsewhere_a_skip_is_a_skip_with_its_reason(tmp_path: Path) -> None:
    result = _child(tmp_path, no_skips=False)
    assert result.returncode == pytest.ExitCode.OK, result.stdout
    assert "SKIPPED [1] test_some.py:7: no such library here" in result.stdout
