"""The RealSense tests skip, with the reason and the fix, where pyrealsense2 cannot load libusb.

A fresh Debian machine has no libusb-1.0: pyrealsense2 then raises a plain ImportError at import, which
pytest >= 9 no longer turns into a skip unless ``exc_type=ImportError`` is given. This runs the RealSense
module in a child pytest whose ``pyrealsense2`` fails to import exactly so, whatever this machine has.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def test_without_libusb_the_realsense_tests_skip_and_say_how_to_enable_them(tmp_path: Path) -> None:
    fake = tmp_path / "pyrealsense2"
    fake.mkdir()
    (fake / "__init__.py").write_text(
        'raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")\n'
    )
    env = {k: v for k, v in os.environ.items() if k != "FLIE_BT_NO_SKIPS"}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-n",
            "0",
            "-p",
            "no:cacheprovider",
            "-rs",
            str(TESTS / "test_realsense_source.py"),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    out = result.stdout + result.stderr
    # A module skipped at import leaves nothing to run: pytest's "no tests collected", not an error (1/2).
    assert result.returncode == pytest.ExitCode.NO_TESTS_COLLECTED, out
    assert out.strip().splitlines()[-1].startswith("1 skipped"), out
    assert "apt-get install libusb-1.0-0" in out, out
