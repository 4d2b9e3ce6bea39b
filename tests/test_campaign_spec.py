"""Campaign files: a valid file gives its matrix; every mistake is located, with a did-you-mean."""

from __future__ import annotations

from pathlib import Path

import pytest

from flie_bt.campaign.matrix import build_tasks
from flie_bt.campaign.spec import check_campaign
from flie_bt.cli import main
from flie_bt.config.marked_yaml import load_yaml_text

DATA = Path(__file__).resolve().parent / "data"
MISSION = DATA / "campaign_mission.yaml"
HEAD = f"missions: [{DATA / 'campaign_mission.yaml'}]\nworlds: [{{generate: {{seed: 1}}}}]\n"
WORLD = Path(__file__).resolve().parents[1] / "missions" / "worlds" / "single_structure.yaml"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _errors(tmp_path: Path, text: str) -> list[str]:
    spec, errors = check_campaign(_write(tmp_path, text))
    assert spec is None and errors
    return [e.format() for e in errors]


def test_the_ci_campaign_has_six_runs_with_their_own_files(tmp_path):
    spec, errors = check_campaign(DATA / "campaign_ci.yaml")
    assert not errors and spec is not None and spec.size == 6
    tasks = build_tasks(spec, tmp_path)
    assert len({t.run_id for t in tasks}) == 6
    task = next(t for t in tasks if t.fault == "dropout")
    mission, _ = load_yaml_text(task.mission_text, "m.yaml")
    world, _ = load_yaml_text(task.world_text, "w.yaml")
    assert mission["backend"]["world"] == "world.yaml" and mission["backend"]["max_time"] == 60
    assert not task.mcap and not task.plots  # campaign runs skip run.mcap and plots unless asked
    assert mission["faults"] == {"depth_dropout": {"fraction": 0.05}}
    # the world's fence replaces the mission's (geofence: world, the default)
    assert mission["safety"]["geofence_min"] == world["geofence"]["min"]
    assert mission["safety"]["geofence_max"] == world["geofence"]["max"]
    assert task.families == "+".join(dict.fromkeys(s["family"] for s in world["generator"]["structures"]))


def test_world_files_keep_the_mission_fence_and_fault_free_runs_drop_faults(tmp_path):
    path = _write(
        tmp_path,
        f"missions: [{MISSION}]\nworlds: [{{file: {WORLD}}}]\nseeds: [0, 3]\nfaults: {{none: {{}}}}\n",
    )
    spec, errors = check_campaign(path)
    assert not errors
    tasks = build_tasks(spec, tmp_path)
    assert [t.seed for t in tasks] == [0, 3] and tasks[0].world == "single_structure"
    mission, _ = load_yaml_text(tasks[1].mission_text, "m.yaml")
    assert "faults" not in mission and mission["backend"]["seed"] == 3
    assert mission["safety"]["geofence_max"] == [9.0, 5.0, 3.5]  # a hand-made world has no fence


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            f"mision: [{MISSION}]\nworlds: [{{generate: {{seed: 1}}}}]\n",
            "c.yaml:1:1: error: mision: unknown key 'mision'",
        ),
        (f"mision: [{MISSION}]\nworlds: [{{generate: {{seed: 1}}}}]\n", "did you mean 'missions'?"),
        (
            f"missions: [{MISSION}]\nworlds:\n  - generate: {{seed: 1, families: [u_shap]}}\n",
            "c.yaml:3:36: error: worlds[0].generate.families[0]: unknown family 'u_shap'",
        ),
        (f"missions: [{MISSION}]\nworlds:\n  - generat: {{seed: 1}}\n", "did you mean 'generate'?"),
        (f"missions: [{MISSION}]\nworlds: [{{file: nowhere.yaml}}]\n", "world file 'nowhere.yaml' not found"),
        (f"missions: [{MISSION}]\nworlds: [{{generate: {{seed: -1}}}}]\n", "worlds[0].generate.seeds"),
        (
            f"{HEAD}faults:\n  a: {{depth_dropot: {{}}}}\n",
            "c.yaml:4:7: error: faults.a.depth_dropot: unknown fault 'depth_dropot'",
        ),
        (
            f"{HEAD}faults:\n  a: {{depth_dropout: {{fraction: 7}}}}\n",
            "faults.a.depth_dropout.fraction",
        ),
        (
            f"missions: [{MISSION}]\nworlds: [{{generate: {{seed: 1}}}}]\ngeofence: wrld\n",
            "did you mean 'world'?",
        ),
        ("worlds: [{generate: {seed: 1}}]\n", "missing required key 'missions'"),
        (f"{HEAD}mcap: 1\n", "mcap: expected true or false, got 1"),
    ],
)
def test_mistakes_are_located(tmp_path, text, expected):
    assert any(expected in e for e in _errors(tmp_path, text)), _errors(tmp_path, text)


def test_a_broken_world_file_is_reported_in_its_own_file(tmp_path):
    world = tmp_path / "broken_world.yaml"
    world.write_text(WORLD.read_text().replace("footprint:", "fotprint:"))
    errors = _errors(tmp_path, f"missions: [{MISSION}]\nworlds: [{{file: {world}}}]\n")
    assert any("broken_world.yaml:" in e and "did you mean 'footprint'?" in e for e in errors), errors


def test_a_mission_off_the_simulator_is_refused(tmp_path):
    scripted = tmp_path / "scripted.yaml"
    scripted.write_text("version: 1\nbackend: {type: scripted}\ntree: {Dummy: {}}\n")
    errors = _errors(tmp_path, f"missions: [{scripted}]\nworlds: [{{generate: {{seed: 1}}}}]\n")
    assert any("c.yaml:1:" in e and "a pybullet mission" in e for e in errors), errors


def test_a_broken_mission_is_reported_in_its_own_file(tmp_path):
    bad = tmp_path / "bad_mission.yaml"
    bad.write_text(
        MISSION.read_text().replace("ExploreE2", "ExploreE9").replace("../../", str(WORLD.parents[2]) + "/")
    )
    errors = _errors(tmp_path, f"missions: [{bad}]\nworlds: [{{generate: {{seed: 1}}}}]\n")
    assert any("bad_mission.yaml:" in e and "ExploreE9" in e for e in errors)


def test_the_command_checks_and_exits_2_on_a_bad_file(tmp_path, capsys):
    assert main(["campaign", str(DATA / "campaign_ci.yaml"), "--check"]) == 0
    assert "valid (6 runs)" in capsys.readouterr().out
    path = _write(tmp_path, "missions: []\nworlds: []\n")
    assert main(["campaign", str(path)]) == 2
    assert "c.yaml:1:" in capsys.readouterr().err
