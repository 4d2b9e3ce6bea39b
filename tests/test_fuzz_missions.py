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
from fuzz_yaml import BOMB, assert_located, damaged, fuzz_settings
from hypothesis import given

from flie_bt.trees import MissionErrors, load_mission_text

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SHIPPED = sorted(MISSIONS.glob("*.yaml"))
FUZZ = fuzz_settings(max_examples=120)


def _load(text: str) -> None:
    try:
        mission = load_mission_text(text, "fuzz.yaml", base_dir=MISSIONS)
    except MissionErrors as exc:
        assert_located(exc.errors)
    else:
        assert mission.root is not None


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_missions_load(path):
    """A shipped mission must load (not merely fail with located errors): what the fuzzing damages."""
    mission = load_mission_text(path.read_text(encoding="utf-8"), str(path), base_dir=MISSIONS)
    assert mission.root is not None


def test_the_fuzzed_missions_are_the_shipped_ones():
    assert {p.name for p in SHIPPED} >= {"single_structure.yaml", "multi_structure.yaml"}


@FUZZ
@given(damaged((MISSIONS / "single_structure.yaml").read_text(encoding="utf-8")))
def test_a_damaged_mission_is_accepted_or_rejected_with_located_errors(text):
    _load(text)


WITH_FAULTS = (MISSIONS / "single_structure.yaml").read_text(encoding="utf-8") + (
    "\nfaults:\n  seed: 3\n  depth_dropout: {fraction: 0.05, start: 10.0}\n"
    "  bad_frames: {probability: 0.1, kind: mixed}\n  mocap_drift: {rate: 0.1, direction: [1, 0, 0]}\n"
    "  mocap_jump: {start: 60, offset: [0.2, 0, 0], yaw_deg: 5}\n"
    "  wind_gust: {force: [2, 0, 0], start: 30, duration: 3}\n  nmpc_failure: {fraction: 0.05}\n"
)


@FUZZ
@given(damaged(WITH_FAULTS))
def test_a_damaged_faults_section_is_accepted_or_rejected_with_located_errors(text):
    _load(text)


DOC_EXAMPLES = Path(__file__).resolve().parent / "data" / "doc_examples.yaml"


@FUZZ
@given(damaged(DOC_EXAMPLES.read_text(encoding="utf-8")))
def test_a_damaged_mission_using_every_construct_is_accepted_or_rejected_with_located_errors(text):
    try:  # composites, decorators, guards, includes with overrides, remaps, subtrees
        load_mission_text(text, "fuzz.yaml", base_dir=DOC_EXAMPLES.parent)
    except MissionErrors as exc:
        assert_located(exc.errors)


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


def test_validate_reports_a_broken_world_file_in_the_world_file(tmp_path):
    world = (MISSIONS / "worlds" / "single_structure.yaml").read_text(encoding="utf-8")
    (tmp_path / "world.yaml").write_text(world.replace("length: 1.2", "length: 1.2e9", 1), encoding="utf-8")
    mission = tmp_path / "mission.yaml"
    mission.write_text(BASE.replace("worlds/single_structure.yaml", "world.yaml"), encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "flie_bt", "validate", str(mission)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert re.search(
        r"^world\.yaml:\d+:\d+: error: structures\[0\]\.walls\[0\]\.length: ", proc.stderr, re.M
    ), proc.stderr
