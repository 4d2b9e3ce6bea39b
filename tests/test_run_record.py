"""BlackboardRecorder: the CLI's recorder, fed by the tree (a READ-only blackboard client) and the backend."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import py_trees
import pytest

from flie_bt import mission_run, runner
from flie_bt.backends.scripted import ScriptedBackend
from flie_bt.report import metrics
from flie_bt.report.summary import SUMMARY_KEYS, read_run_info, read_summary, rebuild_summary
from flie_bt.report.telemetry import read_telemetry
from flie_bt.report.truth import load_truth
from flie_bt.run_record import (
    READ_KEYS,
    BlackboardRecorder,
    FailureReport,
    NmpcTelemetry,
    desired_standoff,
    world_truth,
)
from flie_bt.trees import load_mission_text

FLIE = (Path(__file__).parent / "data" / "scripted_flie.yaml").read_text(encoding="utf-8")


def _run(tmp_path, text=FLIE, backend=None, **kwargs):
    mission = load_mission_text(text, str(tmp_path / "m.yaml"))
    backend = backend or mission_run.make_backend(mission_run.backend_config(mission))
    recorder = BlackboardRecorder(tmp_path / "run", {"mission": "m.yaml"}, plots=False)
    with open(os.devnull, "w") as stream:
        result = runner.run_mission(mission, backend, stream=stream, recorder=recorder, **kwargs)
    return result, recorder, backend


@pytest.fixture(scope="module")
def flie_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("flie")
    result, recorder, backend = _run(tmp)
    return result, recorder, backend


def test_a_flie_mission_is_recorded_with_derived_counters(flie_run):
    result, recorder, _ = flie_run
    assert result.outcome == "complete"
    s = recorder.summary
    assert s is not None and list(s)[: len(SUMMARY_KEYS)] == list(SUMMARY_KEYS)
    assert s == read_summary(recorder.run_dir / "summary.json")
    assert s["outcome"] == "complete" and s["structures_total"] == 1 and s["structures_inspected"] == 1
    assert s["loops"] == 2  # the base loop and one climb on a 1.6 m box from 1 m
    assert s["view_poses"] >= 10
    assert s["coverage"] > 0.9 and s["collisions"] == 0
    assert s["standoff_error_mean_m"] < 0.2 and s["desired_standoff_m"] == 1.0
    tel = read_telemetry(recorder.run_dir / "telemetry.csv")
    assert len(tel) == result.ticks  # one row per control step
    assert np.all(np.diff(tel["t"]) > 0)
    # scored candidates only: SceneRecog's gated scoring scores each loop's first horizon (6) frames,
    # which settle the threshold, and those after it has gone round
    scored = np.isfinite(tel["similarity"]).sum()
    assert 6 * s["loops"] <= scored < s["view_poses"]
    assert np.isfinite(tel["threshold"]).sum() > np.isfinite(tel["similarity"]).sum()
    assert tel["revisit"].sum() >= 1  # the climb came from a revisit
    assert "Inspect" in tel["behaviour"] and "TakeOff" in tel["behaviour"]
    assert np.all(np.diff(tel["loop"]) >= 0) and np.all(np.diff(tel["view_pose"]) >= 0)
    assert (tel["nmpc_ok"] == -1).all()  # the scripted backend has no NMPC: empty columns
    assert s["cloud_points"] > 1000


def test_the_recorder_reads_through_a_read_only_client_and_lets_go(flie_run):
    _, recorder, _ = flie_run
    assert recorder._client is None  # unregistered at finish
    assert "BlackboardRecorder" not in py_trees.blackboard.Blackboard.clients.values()  # uuid -> name


def test_the_client_has_read_access_only(tmp_path):
    seen = {}

    class Spy(BlackboardRecorder):
        def on_tick(self, tree, backend):
            if not seen:
                meta = py_trees.blackboard.Blackboard.metadata
                cid = self._client.id()
                seen["read"] = {k for k, m in meta.items() if cid in m.read}
                seen["write"] = {k for k, m in meta.items() if cid in m.write}
            super().on_tick(tree, backend)

    mission = load_mission_text(FLIE, str(tmp_path / "m.yaml"))
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    with open(os.devnull, "w") as stream:
        runner.run_mission(
            mission, backend, stream=stream, recorder=Spy(tmp_path / "r", plots=False), max_time=1
        )
    assert seen["read"] == {k.name for k in READ_KEYS} and seen["write"] == set()


def test_the_report_rebuilt_from_the_files_is_the_summary_written_determinism(flie_run):
    """Determinism only: the recorder's finish calls the same rebuilder."""
    _, recorder, _ = flie_run
    assert rebuild_summary(recorder.run_dir, write=False, plots=False) == recorder.summary


@dataclass
class _Stats:
    nmpc_solve_times: list = field(default_factory=list)
    nmpc_failures: int = 0


@dataclass
class _Result:
    ok: bool
    solve_time_s: float
    status: str


class NmpcScripted(ScriptedBackend):
    """The scripted backend with PybulletBackend's telemetry attributes: one solve per 0.05 s while
    flying, the 10th solve fails; contact is reported with a failure reason."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.stats = _Stats()
        self.last_nmpc = None
        self.failure = None

    def advance(self, duration):
        super().advance(duration)
        if self._state.value in ("taking_off", "flying", "landing"):
            n = len(self.stats.nmpc_solve_times)
            self.last_nmpc = _Result(n != 9, 0.001 * (1 + n % 3), "ok" if n != 9 else "failed")
            self.stats.nmpc_solve_times.append(self.last_nmpc.solve_time_s)
            self.stats.nmpc_failures += int(not self.last_nmpc.ok)


def test_nmpc_status_comes_from_a_backend_that_offers_it(tmp_path):
    mission = load_mission_text(FLIE, str(tmp_path / "m.yaml"))
    plain = mission_run.make_backend(mission_run.backend_config(mission))
    backend = NmpcScripted(plain.world, intrinsics=plain.intrinsics, start=(0.5, 0.0, 0.0))
    assert isinstance(backend, NmpcTelemetry) and isinstance(backend, FailureReport)
    assert not isinstance(plain, NmpcTelemetry) and not isinstance(plain, FailureReport)
    _, recorder, _ = _run(tmp_path, backend=backend, max_time=5.0)
    tel = read_telemetry(recorder.run_dir / "telemetry.csv")
    solved = tel["nmpc_ok"] >= 0
    assert solved.sum() > 50 and not solved[0]  # nothing solved before the first advance
    assert set(tel["nmpc_status"][i] for i in np.flatnonzero(solved)) == {"ok", "failed"}
    assert np.nanmax(tel["nmpc_solve_ms"]) == pytest.approx(3.0)
    assert recorder.summary["nmpc_failures"] == 1
    assert recorder.summary["nmpc_solve_ms_median"] == pytest.approx(2.0)


def test_a_collision_is_recorded_and_the_failure_kept(tmp_path):
    text = FLIE.replace("start_position: [0.5, 0.0, 0.0]", "start_position: [1.3, 0.0, 0.0]")
    mission = load_mission_text(text, str(tmp_path / "m.yaml"))
    plain = mission_run.make_backend(mission_run.backend_config(mission))

    class Crashing(NmpcScripted):
        def advance(self, duration):
            super().advance(duration)
            if self.time() >= 3.0 and self.failure is None:
                self._state = type(self._state).FAILED
                self.failure = "collision with structure 'box0' at [1.5, 0.0, 1.0] (t = 3.00 s)"

    backend = Crashing(plain.world, intrinsics=plain.intrinsics, start=(1.3, 0.0, 0.0))
    result, recorder, _ = _run(tmp_path, backend=backend)
    assert result.outcome == "vehicle failed"
    assert recorder.summary["outcome"] == "vehicle failed" and recorder.summary["collisions"] == 1
    assert read_run_info(recorder.run_dir)["failure"].startswith("collision with structure 'box0'")
    for name in ("telemetry.csv", "cloud.ply", "shape.ply", "summary.json"):
        assert (tmp_path / "run" / name).is_file()


def test_a_scripted_collision_without_a_reason_counts_as_contact(tmp_path):
    text = FLIE.replace("start_position: [0.5, 0.0, 0.0]", "start_position: [1.45, 0.0, 0.0]")
    text = text.replace(
        "parameters: {d_safety: 1.0}\ninclude: [flie]\ntree: FlieMission",
        "tree: {sequence: [GatherPose, TakeOff]}",
    )
    _, recorder, _ = _run(tmp_path, text=text)
    assert recorder.summary["outcome"] in ("failed", "vehicle failed")
    assert recorder.summary["collisions"] == 1


def test_an_exception_mid_run_still_saves_with_outcome_error(tmp_path):
    class Broken(BlackboardRecorder):
        ticks = 0

        def on_tick(self, tree, backend):
            super().on_tick(tree, backend)
            Broken.ticks += 1
            if Broken.ticks == 60:
                raise RuntimeError("boom")

    mission = load_mission_text(FLIE, str(tmp_path / "m.yaml"))
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    recorder = Broken(tmp_path / "run", plots=False)
    with open(os.devnull, "w") as stream, pytest.raises(RuntimeError, match="boom"):
        runner.run_mission(mission, backend, stream=stream, recorder=recorder)
    assert recorder.summary["outcome"] == "error"
    tel = read_telemetry(recorder.run_dir / "telemetry.csv")
    assert len(tel) > 60 and set(tel["behaviour"][60:]) == {""}  # the safe stop's steps: no behaviour
    assert tel["z"][-1] == pytest.approx(0.0, abs=0.01)
    assert backend.state().flight_state.value == "landed"  # held and landed before saving


def test_world_truth_and_desired_standoff(tmp_path):
    mission = load_mission_text(FLIE.replace("d_safety: 1.0", "d_safety: 0.8"), str(tmp_path / "m.yaml"))
    backend = mission_run.make_backend(mission_run.backend_config(mission))
    (truth,) = world_truth(backend)
    assert truth.volume == pytest.approx(1.6) and truth.boxes.shape == (1, 7)
    assert world_truth(object()) == []
    assert desired_standoff(mission.root, {}) == pytest.approx(0.8)
    assert desired_standoff(py_trees.behaviours.Success(), {"d_safety": 1.5}) == 1.5


def test_the_truth_is_recorded_beside_a_drifting_estimate_and_judges_the_clearance(tmp_path):
    text = FLIE.replace("max_time: 300.0", "max_time: 300.0\n  drift: [0.01, 0, 0]")  # 0.6 m/min
    _, recorder, _ = _run(tmp_path, text)
    tel = read_telemetry(recorder.run_dir / "telemetry.csv")
    offset = tel["x"] - tel["true_x"]
    np.testing.assert_allclose(offset, 0.01 * tel["t"], atol=1e-9)  # estimate = truth + drift · t
    truth = load_truth(recorder.run_dir / "truth.npz")
    assert recorder.summary["min_clearance_m"] == pytest.approx(
        metrics.min_clearance(tel.true_position(), truth), abs=1e-6
    )
    assert recorder.summary["min_clearance_m"] != pytest.approx(metrics.min_clearance(tel.position(), truth))
