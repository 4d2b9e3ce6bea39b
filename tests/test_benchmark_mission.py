"""benchmarks/mission.py's timers: they wrap the perception and scene calls where the behaviours make them,
and put them back. Issue 14 moved ``exclude_near`` out of behaviours/common.py, and the benchmark then
failed at start unnoticed: no test ran it (a whole mission is too slow for a test; this is not)."""

from __future__ import annotations

import numpy as np
from benchmark_script import load

import flie_bt.behaviours.inspect as inspect_mod
from flie_bt.perception.scene import SceneRecognizer

bench = load("mission", "flie_mission_benchmark")


def test_the_timers_wrap_the_behaviours_perception_and_scene_calls_and_put_them_back():
    exclude_near, update = inspect_mod.exclude_near, SceneRecognizer.update
    timers = bench.Timers()
    with bench.patched(timers):
        assert inspect_mod.exclude_near is not exclude_near and SceneRecognizer.update is not update
        inspect_mod.exclude_near(np.zeros((2, 3)), None, 0.5)
    assert timers.calls == {"perception": 1}
    assert inspect_mod.exclude_near is exclude_near and SceneRecognizer.update is update
