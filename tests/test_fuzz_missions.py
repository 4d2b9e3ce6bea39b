"""Fuzzing the mission loader: damaged mission files are accepted or rejected with located errors.

Field engineers edit missions by hand; a typo must never end in a Python traceback. Each example takes
the shipped mission, damages it (tests/fuzz_yaml.py: structural edits, textual edits, bounded alias
bombs) and loads it: the result is either a Mission or :class:`MissionErrors` whose every error names a
file, a line and a column. ``flie-bt validate`` is run as a subprocess on a few generated bad files.
Deterministic (``derandomize=True``) and bounded.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from fuzz_yaml import BOMB, assert_located, damaged
from hypothesis import HealthCheck, given, settings

from flie_bt.trees import MissionErrors, load_mission_text

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SHIPPED = sorted(MISSIONS.glob("*.yaml"))
FUZZ = settings(
    max_examples=120,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)


def _load(text: str) -> None:
    try:
        mission = load_mission_text(text, "fuzz.yaml", base_dir=MISSIONS)
    except MissionErrors as exc:
        assert_located(exc.errors)
    else:
        assert mission.root is not None


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_missions_load(path):
    _load(path.read_text(encoding="utf-8"))


@FUZZ
@given(damaged((MISSIONS / "single_structure.yaml").read_text(encoding="utf-8")))
def test_a_damaged_mission_is_accepted_or_rejected_with_located_errors(text):
    _load(text)


BASE = (MISSIONS / "single_structure.yaml").read_text(encoding="utf-8")
BAD_FILES = {
    "typo.yaml": BASE.replace("d_safety: 1.0", "d_safty: 1.0"),
    "syntax.yaml": BASE.replace("camera:", "camera: [", 1),
    "nan.yaml": BASE.replace("altitude: 1.0", "altitude: .nan"),
    "bomb.yaml": BOMB + BASE,
    "fault.yaml": BASE + "\nfaults:\n  depth_noize: {scale: 2.0}\n",
    "huge.yaml": BASE.replace("altitude: 1.0", "altitude: 1" + "0" * 400),
}


def test_validate_exits_2_with_a_located_message_on_generated_bad_files(tmp_path):
    files = []
    for name, text in BAD_FILES.items():
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        files.append(path)
    (tmp_path / "worlds").symlink_to(MISSIONS / "worlds")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"version: 1\n\xff\xfe tree: Land\n")
    files.append(binary)
    for path in files:
        proc = subprocess.run(
            [sys.executable, "-m", "flie_bt", "validate", str(path)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 2, (path.name, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr, proc.stderr
        located = re.compile(rf"^{re.escape(str(path))}:\d+:\d+: error: ", re.MULTILINE)
        assert located.search(proc.stderr), (path.name, proc.stderr)
