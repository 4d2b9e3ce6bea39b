"""End to end over MAVLink: `python -m flie_bt.vehicle_sim` in its own process on 127.0.0.1, the
single-structure mission flown by the MAVLink backend (attitude control: the NMPC here, SET_ATTITUDE_TARGET
there) to the same outcome as the PyBullet run; Ctrl-C holds and lands. ~40 s and ~10 s of wall time."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pymavlink", exc_type=ImportError)  # the `vehicle` extra

from flie_bt.mission_run import backend_config, make_backend
from flie_bt.platform import FlightState
from flie_bt.runner import run_mission
from flie_bt.trees import check_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_structure_mavlink.yaml"
WORLD = ROOT / "missions" / "worlds" / "single_structure.yaml"


@pytest.fixture
def vehicle_sim():
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "flie_bt.vehicle_sim",
            "--world",
            str(WORLD),
            "--mavlink",
            "udpin:127.0.0.1:0",
            "--channel",
            "127.0.0.1:0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    deadline = time.monotonic() + 60.0
    line = ""
    while time.monotonic() < deadline and proc.poll() is None:
        line = proc.stdout.readline()
        if line.startswith("vehicle-sim ready"):
            break
    assert line.startswith("vehicle-sim ready"), (
        f"the simulator did not start: {proc.stderr.read() if proc.poll() is not None else line}"
    )
    fields = dict(item.split("=", 1) for item in line.split()[2:])
    yield fields["mavlink"], fields["channel"], proc
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def mission_for(tmp_path, mavlink, channel):
    """single_structure.yaml with its backend and safety sections swapped for single_structure_mavlink.yaml's:
    the same mission, only the vehicle and its safety rules changed (so the two cannot drift apart)."""
    import yaml

    base = yaml.safe_load((ROOT / "missions" / "single_structure.yaml").read_text(encoding="utf-8"))
    ours = yaml.safe_load(MISSION.read_text(encoding="utf-8"))
    backend = dict(ours["backend"], connection=mavlink, sim_channel=channel)
    base["backend"] = backend
    base["safety"] = ours["safety"]  # its one safety section: the runner's rules and the link's
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(base, sort_keys=False), encoding="utf-8")
    mission, errors, _ = check_mission(str(path))
    assert not errors, errors
    return mission


def test_the_mission_file_validates_and_differs_only_in_the_backend():
    import yaml

    mission, errors, _ = check_mission(str(MISSION))
    assert not errors and mission is not None
    base = yaml.safe_load((ROOT / "missions" / "single_structure.yaml").read_text(encoding="utf-8"))
    ours = yaml.safe_load(MISSION.read_text(encoding="utf-8"))
    # the same tree; parameters are kept equal by hand (the end-to-end test uses single_structure.yaml's)
    for section in ("tree", "include"):
        assert ours.get(section) == base.get(section), section


def sim_log(proc):
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    return err


def test_the_single_structure_mission_completes_over_mavlink(tmp_path, vehicle_sim):
    mavlink, channel, proc = vehicle_sim
    mission = mission_for(tmp_path, mavlink, channel)
    backend = make_backend(backend_config(mission))
    try:
        result = run_mission(mission, backend, display="none")
        assert result.outcome == "complete", (result.messages, backend.log[-10:])  # as the PyBullet run
        assert backend.flight_state in (FlightState.LANDED, FlightState.DISARMED)
        assert backend.events == [] and backend.failure is None
        assert backend.camera.frames > 10
        assert backend.link.sent["SET_ATTITUDE_TARGET"] > 0.9 * result.time * 20  # 20 Hz
        print(f"mission time {result.time:.1f} s, {result.ticks} ticks, {backend.camera.frames} frames")
    finally:
        backend.close()
    log = sim_log(proc)
    assert "rejected" not in log
    assert "mode OFFBOARD (commanded)" in log and "mode AUTO.LAND (commanded)" in log


class _CtrlC:
    """A recorder that presses Ctrl-C once the vehicle has flown for a few seconds."""

    def __init__(self, after):
        self.after = after
        self.pressed = False

    def start(self, mission, backend, tree):
        self.backend = backend

    def on_tick(self, tree, backend):  # also called during the hold that follows: press only once
        if not self.pressed and backend.flight_state is FlightState.FLYING and backend.time() > self.after:
            self.pressed = True
            raise KeyboardInterrupt

    def finish(self, outcome, interrupted, messages=()):
        self.outcome = outcome


def test_ctrl_c_holds_and_lands_over_mavlink(tmp_path, vehicle_sim):
    mavlink, channel, proc = vehicle_sim
    mission = mission_for(tmp_path, mavlink, channel)
    backend = make_backend(backend_config(mission))
    try:
        result = run_mission(mission, backend, display="none", recorder=_CtrlC(after=8.0))
        assert result.interrupted and result.outcome == "interrupted"
        assert "landed" in result.messages
        assert any(m.startswith("holding at") and "for 1 s" in m for m in result.messages)  # hold_time
        assert backend.flight_state in (FlightState.LANDED, FlightState.DISARMED)
    finally:
        backend.close()
    assert "mode AUTO.LAND (commanded)" in sim_log(proc)
