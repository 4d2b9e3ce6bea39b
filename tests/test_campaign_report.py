"""The campaign's table, summary and plots, from rows (no flight)."""

from __future__ import annotations

from pathlib import Path

from flie_bt.campaign.report import groups, stats, summary_markdown, write_plots
from flie_bt.campaign.results import (
    COLUMNS,
    append_row,
    comparable,
    failure_reason,
    read_rows,
    write_csv,
)


def _row(run_id, families, complete, coverage, collisions=0, **extra):
    return {
        "run_id": run_id,
        "mission": "m",
        "world": run_id,
        "families": families,
        "seed": 0,
        "fault": "none",
        "outcome": "complete" if complete else "vehicle failed",
        "complete": complete,
        "failure_reason": "" if complete else "collision with structure 'x'",
        "collisions": collisions,
        "min_clearance_m": 0.9 if complete else 0.1,
        "coverage": coverage,
        "volume_error": -0.1,
        "wall_time_s": 12.0,
        **extra,
    }


ROWS = [_row("a", "l_shape+wall", True, 0.9), _row("b", "wall", False, 0.5, 1), _row("c", "", True, 0.8)]


def test_a_run_counts_for_every_family_of_its_world_and_a_file_world_under_its_name():
    by = groups(ROWS)
    assert {k: [r["run_id"] for r in v] for k, v in by.items()} == {
        "c": ["c"],
        "l_shape": ["a"],
        "wall": ["a", "b"],
    }
    wall = stats(by["wall"])
    assert wall["completion"] == 0.5 and wall["collisions"] == 1 and wall["runs_with_collision"] == 1
    assert wall["min_clearance_m"] == 0.1 and wall["coverage_median"] == 0.7 and wall["coverage_min"] == 0.5


def test_the_summary_names_every_run_that_did_not_complete():
    text = summary_markdown("demo", ROWS, planned=4)
    assert "3 of 4 runs finished" in text and "## By family" in text and "## By fault" in text
    assert "| b | wall | vehicle failed | collision with structure 'x' |" in text


def test_plots_are_written(tmp_path: Path):
    names = {p.name for p in write_plots(ROWS, tmp_path)}
    assert names == {"completion.png", "collisions.png", "coverage.png", "volume_error.png"}
    assert all((tmp_path / n).stat().st_size > 1000 for n in names)
    assert write_plots([], tmp_path / "none") == []


def test_rows_survive_a_torn_last_line_and_unfinished_runs_are_not_results(tmp_path: Path):
    path = tmp_path / "results.jsonl"
    for row in ROWS:
        append_row(path, row)
    append_row(path, {**ROWS[0], "run_id": "d", "outcome": "interrupted"})
    with path.open("a") as f:
        f.write('{"run_id": "e", "outc')  # killed mid-write
    assert sorted(read_rows(path)) == ["a", "b", "c"]
    write_csv(tmp_path / "results.csv", ROWS)
    assert (tmp_path / "results.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    assert comparable([{**ROWS[0], "wall_time_s": 99.0}]) == comparable([ROWS[0]])


def test_failure_reasons():
    assert failure_reason("complete", {}) == ""
    assert (
        failure_reason("vehicle failed", {"failure": "collision with structure 'w'"})
        == "collision with structure 'w'"
    )
    info = {"messages": ["mission time limit 600 s reached", "holding at (1, 2, 1), landing", "landed"]}
    assert failure_reason("timeout", info) == "timeout: mission time limit 600 s reached"
    assert failure_reason("failed", {"messages": []}) == "failed"
