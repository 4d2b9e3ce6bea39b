"""Campaigns flown for real: the 6-run CI campaign on the local pool and on a local Ray give the same
table (timings apart); a finished campaign is not flown again; a dead worker's run is flown once more;
Ctrl-C lands the run in flight, keeps its record, and the next invocation flies it again.

The missions are short (tests/data/campaign_mission.yaml: take off, one E2 turn, land; ~5 s each) but
real: PyBullet, the NMPC, the camera, the run directories. The local Ray is started and stopped here.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flie_bt.campaign.execute import base_row
from flie_bt.campaign.executors import LocalPool, RayExecutor
from flie_bt.campaign.results import COLUMNS, comparable, read_rows
from flie_bt.campaign.run import run_campaign
from flie_bt.campaign.spec import load_campaign
from flie_bt.cli import main
from flie_bt.report.telemetry import read_telemetry

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
CI = DATA / "campaign_ci.yaml"


@pytest.fixture(scope="module")
def pool_campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    code = main(["campaign", str(CI), "--out", str(out), "--jobs", "2", "--no-progress"])
    return code, out


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_the_pool_flies_every_run_into_its_own_run_directory(pool_campaign):
    code, out = pool_campaign
    assert code == 0
    rows = read_rows(out / "results.jsonl")
    assert len(rows) == 6
    for row in rows.values():
        assert set(COLUMNS) <= set(row)
        run = out / row["run_dir"]
        summary = json.loads((run / "summary.json").read_text())
        assert row["outcome"] == summary["outcome"] and row["coverage"] == summary["coverage"]
        assert (run / "telemetry.csv").is_file() and (run.parent / "mission.yaml").is_file()
        assert row["attempts"] == 1 and row["collisions"] == 0
    header = (out / "results.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    assert "## By family" in (out / "summary.md").read_text()
    assert {p.name for p in (out / "plots").iterdir()} == {
        "completion.png",
        "collisions.png",
        "coverage.png",
        "volume_error.png",
    }


def test_ray_gives_the_pools_table(pool_campaign, local_ray, tmp_path):
    _, pool_out = pool_campaign
    code = main(["campaign", str(CI), "--out", str(tmp_path), "--ray", "--no-progress"])
    assert code == 0
    ray_rows = read_rows(tmp_path / "results.jsonl").values()
    assert comparable(ray_rows) == comparable(read_rows(pool_out / "results.jsonl").values())
    assert all((tmp_path / r["run_dir"] / "summary.json").is_file() for r in ray_rows)


def test_a_finished_campaign_is_not_flown_again(pool_campaign):
    _, out = pool_campaign
    before = (out / "results.jsonl").read_text()

    class NoRuns:
        def execute(self, tasks, on_row):
            raise AssertionError(f"nothing should run, got {len(tasks)} tasks")

        def stop(self):
            pass

    result = run_campaign(load_campaign(CI), out, NoRuns(), progress=False)
    assert result.complete and result.skipped == 6
    assert (out / "results.jsonl").read_text() == before


def crash_first_attempt(task):
    """A worker that dies (as a segfault would) the first time it takes run gen1; no flight."""
    if task.attempt == 1 and "gen1" in task.run_id:
        os._exit(3)
    return {**base_row(task), "outcome": "complete", "complete": True}


def test_the_pool_flies_a_dead_workers_run_once_more(tmp_path):
    result = run_campaign(load_campaign(CI), tmp_path, LocalPool(2, run=crash_first_attempt), progress=False)
    rows = {r["world"]: r for r in result.rows if r["fault"] == "none"}
    assert result.complete
    assert rows["gen1-n1"]["attempts"] == 2 and rows["gen1-n1"]["complete"]
    assert "BrokenProcessPool" in rows["gen1-n1"]["worker_failures"]
    # the runs the broken pool had not begun are flown without counting an attempt (two jobs: at most
    # one other run was in flight when gen1's worker died)
    assert sum(r["attempts"] for r in result.rows) <= 6 + 2 + 1


def test_ray_flies_a_dead_workers_run_once_more_and_records_a_second_death(local_ray, tmp_path):
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    result = run_campaign(
        load_campaign(CI), tmp_path / "a", RayExecutor(run=crash_first_attempt), progress=False
    )
    row = next(r for r in result.rows if r["world"] == "gen1-n1")
    assert row["attempts"] == 2 and row["complete"] and row["worker_failures"]
    assert sum(r["attempts"] for r in result.rows) == 6 + 2  # two gen1 runs, one retry each

    def always_crash(task):
        os._exit(3)

    result = run_campaign(load_campaign(CI), tmp_path / "b", RayExecutor(run=always_crash), progress=False)
    assert all(r["outcome"] == "worker failed" and r["attempts"] == 2 for r in result.rows)
    assert len(result.rows) == 6


def test_ctrl_c_lands_the_run_in_flight_and_the_next_invocation_flies_it(tmp_path):
    campaign = tmp_path / "two.yaml"
    campaign.write_text(
        f"name: two\nmissions: [{DATA / 'campaign_mission.yaml'}]\n"
        "worlds: [{generate: {seed: 1, structures: 1}}]\nseeds: [0, 1]\nmax_time: 60\n"
    )
    out = tmp_path / "out"
    command = [sys.executable, "-m", "flie_bt", "campaign", str(campaign), "--out", str(out), "--jobs", "1"]
    proc = subprocess.Popen(
        [*command, "--no-progress"],
        cwd=ROOT,
        start_new_session=True,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    telemetry = out / "runs" / "campaign_mission__gen1-n1__s0__mission" / "run" / "telemetry.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (
        not telemetry.exists() or len(telemetry.read_text().splitlines()) < 60
    ):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C: the whole process group
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1, output
    run = telemetry.parent
    info = json.loads((run / "run.json").read_text())
    assert info["outcome"] == "interrupted" and "landed" in info["messages"]
    assert float(read_telemetry(telemetry)["z"][-1]) < 0.15  # on the ground, the record kept
    # neither run has a result: the first was stopped, the second never began
    assert read_rows(out / "results.jsonl") == {}
    assert not (out / "runs" / "campaign_mission__gen1-n1__s1__mission" / "run").exists()

    again = subprocess.run([*command, "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert len(read_rows(out / "results.jsonl")) == 2
    assert (run.parent / "run.interrupted-1" / "run.json").is_file()  # the stopped attempt is kept


def no_flight(task):
    """A run that does not fly (the progress bar's test needs rows, not missions)."""
    return {**base_row(task), "outcome": "complete", "complete": True}


def test_the_progress_bar_counts_the_runs(tmp_path, capsys):
    result = run_campaign(load_campaign(CI), tmp_path, LocalPool(1, run=no_flight), progress=True)
    assert result.complete and len(result.rows) == 6
    err = capsys.readouterr().err
    assert "6/6" in err and "6 complete, 0 not" in err
