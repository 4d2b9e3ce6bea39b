"""The fault campaign's CI subset (issue 7; the whole campaign is benchmarks/faults.py).

The single-structure mission, flown by ``flie-bt run`` in PyBullet, one seed each: with motion-capture
drift of 0.1 m/min and with 5 % depth dropouts it completes with coverage >= 0.85 and no collision; with
the camera stalled for a minute mid-inspection (longer than GatherFrame's 10 s ``frame_timeout``) it
holds and lands, with the outcome saying why, and no collision; so it does when the NMPC fails for good
(the runner's controller watchdog). About 20 s wall a mission.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from benchmark_script import load

campaign = load("faults", "flie_fault_campaign")


@pytest.mark.parametrize("fault", ["mocap_drift", "depth_dropout"])
def test_the_mission_completes_under_drift_and_dropouts(fault: str, tmp_path: Path) -> None:
    run = campaign.run_one(fault, 0, tmp_path)
    assert run["outcome"] == "complete", run
    assert run["exit_code"] == 0
    assert run["coverage"] >= 0.85, run
    assert run["collisions"] == 0 and run["min_clearance_m"] >= 0.5, run
    assert run["fault_events"].get(fault), f"the fault never fired: {run['fault_events']}"


def test_a_long_camera_stall_holds_and_lands_safely(tmp_path: Path) -> None:
    run = campaign.run_one("camera_stall_long", 0, tmp_path)
    assert run["fault_events"].get("camera_stall"), run  # the stall happened (at 40 s, mid-inspection)
    assert run["outcome"].startswith("camera failed: no valid frame for 10.0 s"), run
    assert run["safe"] and run["landed"] and run["collisions"] == 0, run
    assert run["sim_time_s"] < 40.0 + 10.0 + 30.0  # stalled at 40 s, gave up at 50 s, landed soon after


def test_a_controller_that_fails_for_good_holds_and_lands(tmp_path: Path) -> None:
    run = campaign.run_one("nmpc_failure_permanent", 0, tmp_path)
    assert run["fault_events"].get("nmpc_failure"), run
    assert run["outcome"] == "controller failed: no good position-controller solve for 2.0 s", run
    assert run["safe"] and run["landed"] and run["collisions"] == 0, run
    assert run["sim_time_s"] < 40.0 + 2.0 + 10.0  # failed at 40 s, gave up at 42 s, landed from ~1-2 m


def test_the_campaign_flies_the_shipped_mission_on_its_world_with_each_fault(tmp_path: Path) -> None:
    from flie_bt.campaign.matrix import build_tasks
    from flie_bt.campaign.spec import load_campaign
    from flie_bt.config.marked_yaml import load_yaml_text

    path = tmp_path / "c.yaml"
    path.write_text(campaign.campaign_text(["none", "depth_dropout"], [0, 1]))
    tasks = build_tasks(load_campaign(path), tmp_path / "out")
    assert [(t.fault, t.seed) for t in tasks] == [
        ("none", 0),
        ("depth_dropout", 0),
        ("none", 1),
        ("depth_dropout", 1),
    ]
    world = (campaign.MISSION.parent / "worlds" / "single_structure.yaml").read_text()
    assert all(t.world_text == world for t in tasks)
    mission, _ = load_yaml_text(tasks[1].mission_text, "m.yaml")
    assert mission["faults"] == {"depth_dropout": {"fraction": 0.05}} and mission["backend"]["seed"] == 0
    assert mission["safety"]["geofence_max"] == [9.0, 5.0, 3.5]  # the shipped world has no fence of its own
    assert "faults" not in load_yaml_text(tasks[0].mission_text, "m.yaml")[0]
