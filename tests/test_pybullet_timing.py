"""The timing helper runs and reports the fields the mission benchmark reads (no wall-time asserts)."""

from flie_bt.backends.pybullet.timing import main, measure


def test_measure_reports_render_and_control_costs():
    render, control = measure(frames=1, steps=3)
    assert render["name"] == "pybullet.render_frame" and render["resolution"] == "848x480"
    assert render["median_ms"] > 0 and 0 < render["valid_fraction"] <= 1
    assert control["name"] == "pybullet.control_step" and control["physics_steps"] == 12
    assert control["median_ms"] > 0 and control["nmpc_solve_median_ms"] > 0
    assert control["cpu_mean_ms"] > 0 and render["cpu_median_ms"] > 0


def test_main_prints_json_lines(capsys):
    main(["--frames", "1", "--steps", "2"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("{") for line in lines)
