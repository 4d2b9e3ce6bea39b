"""The runner's safety rules (flie_bt.safety): geofence, controller watchdog, a tree that ends airborne."""

from __future__ import annotations

import dataclasses
import logging
import os

import numpy as np
import pytest

from flie_bt import mission_run, runner
from flie_bt.platform import BackendError, FlightState, Reference, VehicleState
from flie_bt.safety import Facts, FencedBackend, SafetyMonitor, SafetyParams
from flie_bt.trees import MissionErrors, load_mission_text

FENCE = {"geofence_min": (-1.0, -1.0, -0.5), "geofence_max": (3.0, 1.0, 2.0)}


def state(position, since=None) -> VehicleState:
    return VehicleState(np.asarray(position, dtype=float), 0.0, 0.0, controller_failing_since=since)


def at(now, position, since=None) -> Facts:
    """The facts of a state at ``position`` at backend time ``now``."""
    return Facts.of_state(state(position, since), now)


# ------------------------------------------------------------------------------------------- the monitor
def test_no_rules_never_fire():
    monitor = SafetyMonitor()
    assert monitor.check(at(1.0, [1e6, -1e6, 1e6], since=0.0)) is None  # timeout 2 s not reached
    assert monitor.violation is None


def test_leaving_the_fence_fires_once_and_is_kept():
    monitor = SafetyMonitor(SafetyParams(**FENCE))
    assert monitor.check(at(1.0, [2.9, 0.0, 1.0])) is None
    first = monitor.check(at(2.0, [3.2, 0.0, 1.0]))
    assert first is not None and first.kind == "geofence" and first.time == 2.0
    assert first.outcome == "geofence: the vehicle left the fence at [3.2, 0.0, 1.0]"
    assert monitor.check(at(3.0, [0.0, 0.0, 1.0])) is first  # back inside: the run still ends


def test_the_controller_watchdog_fires_after_its_timeout():
    monitor = SafetyMonitor(SafetyParams(controller_timeout=2.0))
    assert monitor.check(at(11.9, [0, 0, 1], since=10.0)) is None
    fired = monitor.check(at(12.0, [0, 0, 1], since=10.0))
    assert fired is not None and fired.kind == "controller"
    assert fired.outcome.startswith("controller failed: no good position-controller solve for 2.0 s")


def test_a_zero_controller_timeout_is_off():
    monitor = SafetyMonitor(SafetyParams(controller_timeout=0.0))
    assert monitor.check(at(1e6, [0, 0, 1], since=0.0)) is None


def test_the_link_rules_fire_in_order_each_with_its_outcome():
    """heartbeat, camera stall, geofence (the MAVLink backend's monitor); 0 turns a timeout off."""
    params = SafetyParams(**FENCE, heartbeat_timeout=1.5, camera_timeout=1.0)

    def first(**facts):
        return SafetyMonitor.for_link(params).check(Facts(10.0, **facts))

    assert first(position=np.zeros(3), heartbeat_age=0.2) is None
    assert first(position=np.zeros(3), heartbeat_age=1.49, camera_waiting_since=9.01) is None  # just under
    lost = first(position=np.zeros(3), heartbeat_age=1.51, camera_waiting_since=9.0)
    assert lost.kind == "heartbeat" and lost.outcome == "link lost: no flight-controller heartbeat for 1.51 s"
    stalled = first(heartbeat_age=0.2, camera_waiting_since=9.0, position=np.array([5.0, 0, 1]))
    assert stalled.outcome == "camera failed: no camera frame for 1.00 s"
    assert first(heartbeat_age=0.2, position=np.array([5.0, 0, 1])).kind == "geofence"
    assert first(position=None, heartbeat_age=0.2) is None  # not airborne: the fence is not checked
    off = SafetyMonitor.for_link(SafetyParams(heartbeat_timeout=0.0, camera_timeout=0.0))
    assert off.check(Facts(10.0, heartbeat_age=100.0, camera_waiting_since=0.0)) is None


def test_a_monitor_keeps_every_event_and_logs_it(caplog):
    caplog.set_level("WARNING", logger="test.safety")
    monitor = SafetyMonitor.for_link(SafetyParams(), logging.getLogger("test.safety"))
    monitor.record(1.0, "takeover", "mode POSCTL: setpoints stopped")
    monitor.record(2.0, "camera", "no camera frame within 10 s of arming")
    assert [e.kind for e in monitor.events] == ["takeover", "camera"] and monitor.violation.time == 1.0
    assert monitor.check(Facts(3.0, heartbeat_age=99.0)) is monitor.violation  # the first one stays
    assert "safety (takeover) at t=1.00 s" in caplog.text


@pytest.mark.parametrize(
    "params, match",
    [
        ({"geofence_min": (0, 0, 0)}, "both"),
        ({"geofence_min": (0, 0, 0), "geofence_max": (1, 0, 1)}, "below"),
    ],
)
def test_a_bad_fence_is_refused(params, match):
    with pytest.raises(ValueError, match=match):
        SafetyParams(**params)


class Recording:
    """A backend double: keeps the references it is sent."""

    def __init__(self) -> None:
        self.references: list[Reference] = []
        self.extra = "passed through"

    def set_reference(self, reference: Reference) -> None:
        self.references.append(reference)

    def time(self) -> float:
        return 7.0


def test_the_fenced_backend_refuses_a_reference_outside_and_records_it():
    inner, monitor = Recording(), SafetyMonitor(SafetyParams(**FENCE))
    fenced = FencedBackend(inner, monitor)
    fenced.set_reference(Reference(np.array([1.0, 0.0, 1.0]), 0.0))
    with pytest.raises(BackendError, match=r"reference \[5.0, 0.0, 1.0\] is outside the fence"):
        fenced.set_reference(Reference(np.array([5.0, 0.0, 1.0]), 0.0))
    assert [r.position[0] for r in inner.references] == [1.0]  # the outside one was never sent
    assert monitor.violation is not None and monitor.violation.time == 7.0
    assert fenced.extra == "passed through"


def test_a_take_off_above_the_fence_is_refused():
    text = HEADER.replace("DRIFT", "0").replace("TakeOff: {altitude: 1.0}", "TakeOff: {altitude: 4.0}")
    result, backend, _ = run(text + "            - Running\n")
    assert result.outcome == "geofence: reference [0.0, 0.0, 4.0] is outside the fence"
    assert backend.state().position[2] < 0.01  # never left the ground


# ------------------------------------------------------------------------------------------- the section
def test_the_safety_section_is_checked_with_locations():
    text = "backend: {type: scripted}\nsafety:\n  geofence_min: [0, 0]\n  controler_timeout: 1\n"
    text += "tree: Success\n"
    with pytest.raises(MissionErrors) as err:
        load_mission_text(text, "m.yaml")
    report = str(err.value)
    assert "m.yaml:3:17: error: safety.geofence_min" in report and "a list of 3 numbers" in report
    assert "safety.controler_timeout" in report and "did you mean 'controller_timeout'" in report


def test_a_fence_with_one_corner_is_an_error():
    with pytest.raises(MissionErrors, match="geofence_min and geofence_max"):
        load_mission_text(
            "backend: {type: scripted}\nsafety: {geofence_min: [0, 0, 0]}\ntree: Success\n", "m.yaml"
        )


def test_the_safety_section_reaches_the_mission():
    mission = load_mission_text(
        "backend: {type: scripted}\n"
        "safety: {geofence_min: [-1, -1, -1], geofence_max: [1, 1, 1], controller_timeout: 0}\n"
        "tree: Success\n",
        "m.yaml",
    )
    assert mission.safety == {
        "geofence_min": [-1.0, -1.0, -1.0],
        "geofence_max": [1.0, 1.0, 1.0],
        "controller_timeout": 0.0,
    }


# ------------------------------------------------------------------------------------------- in a run
HEADER = """
backend: {type: scripted, tick_period: 0.1, max_time: 120, drift: [DRIFT, 0, 0]}
camera: {width: 32, height: 20}
safety: {geofence_min: [-2, -2, -0.5], geofence_max: [3, 2, 2.5]}
tree:
  sequence:
    memory: false
    children:
      - GatherPose
      - sequence:
          memory: true
          children:
            - TakeOff: {altitude: 1.0}
"""


def run(text: str, backend=None):
    mission = load_mission_text(text, "m.yaml")
    backend = (
        backend if backend is not None else mission_run.make_backend(mission_run.backend_config(mission))
    )
    recorder = Messages()
    with open(os.devnull, "w") as stream:
        result = runner.run_mission(mission, backend, stream=stream, recorder=recorder)
    return result, backend, recorder


class Messages:
    """A recorder that keeps what finish() is told."""

    def start(self, mission, backend, tree):
        pass

    def on_tick(self, tree, backend):
        pass

    def finish(self, outcome, interrupted, messages=()):
        self.outcome, self.messages = outcome, list(messages)


def test_a_reference_outside_the_fence_is_never_flown_and_the_vehicle_lands():
    text = HEADER.replace("DRIFT", "0") + "            - GoTo: {position: [6.0, 0.0, 1.0], yaw: 0.0}\n"
    result, backend, recorder = run(text)
    assert result.outcome == "geofence: reference [6.0, 0.0, 1.0] is outside the fence"
    assert result.exit_code == runner.EXIT_FAILED
    assert backend.state().flight_state == FlightState.LANDED
    assert max(r.position[0] for r in backend.references) < 0.1  # held at the take-off point
    assert recorder.outcome == result.outcome
    assert recorder.messages[0] == "safety: " + result.outcome and recorder.messages[-1] == "landed"


def test_an_estimate_that_drifts_out_of_the_fence_ends_the_run():
    text = HEADER.replace("DRIFT", "0.5") + "            - Running\n"
    result, backend, _ = run(text)
    assert result.outcome.startswith("geofence: the vehicle left the fence at [3.0")
    assert 6.0 <= result.time <= 9.0  # 3 m at 0.5 m/s (plus the landing)
    assert backend.state().flight_state == FlightState.LANDED


class FailingController:
    """The scripted backend with a position controller that fails for good from ``at`` seconds on."""

    def __init__(self, inner, at: float) -> None:
        self._inner, self._at = inner, at

    def state(self) -> VehicleState:
        s = self._inner.state()
        if s.stamp >= self._at and s.flight_state is not FlightState.LANDED:
            return dataclasses.replace(s, controller_failing_since=self._at)
        return s

    def __getattr__(self, name):
        return getattr(self._inner, name)


def test_a_controller_failing_for_good_holds_and_lands():
    text = HEADER.replace("DRIFT", "0").replace("safety: {", "safety: {controller_timeout: 1.5, ")
    text += "            - Running\n"
    mission = load_mission_text(text, "m.yaml")
    backend = FailingController(mission_run.make_backend(mission_run.backend_config(mission)), at=5.0)
    result, _, recorder = run(text, backend)
    assert result.outcome == "controller failed: no good position-controller solve for 1.5 s"
    assert backend.state().flight_state == FlightState.LANDED
    assert recorder.messages[1].startswith("holding at (0.0, 0.0, 1.0)")


def test_a_tree_that_ends_in_the_air_is_followed_by_a_landing():
    text = HEADER.replace("DRIFT", "0") + "            - Failure\n"
    result, backend, recorder = run(text)
    assert result.outcome == "failed"
    assert backend.state().flight_state == FlightState.LANDED
    assert recorder.messages[0] == "the tree ended (FAILURE) with the vehicle in the air"
