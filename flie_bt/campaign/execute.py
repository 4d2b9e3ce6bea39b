"""One run of a campaign, as a worker flies it: write its files, ``flie-bt run`` it, read its row.

The run is the ordinary ``flie-bt run`` (flie_bt.mission_run) into ``runs/<id>/run`` with its output in
``runs/<id>/run.log``, so a campaign's run directory is exactly what a single run leaves. A directory
left by an interrupted or killed attempt is kept, renamed ``run.interrupted-N`` (nothing recorded is
lost), and the run starts afresh.

Signals: a pool worker ignores SIGINT between runs (so Ctrl-C does not kill an idle worker and break
the pool) and takes it during a run, where the runner holds, lands and saves (outcome ``interrupted``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import time
from pathlib import Path
from typing import Any

from flie_bt.campaign.matrix import RunTask
from flie_bt.campaign.results import row_from_run


def base_row(task: RunTask) -> dict[str, Any]:
    """The campaign's own columns of a run's row."""
    return {
        "run_id": task.run_id,
        "mission": task.mission,
        "world": task.world,
        "families": task.families,
        "seed": task.seed,
        "fault": task.fault,
        "attempts": task.attempt,
        "worker_failures": "",
        "run_dir": f"runs/{task.run_id}/run",
    }


def ignore_sigint() -> None:
    """Pool-worker initializer: an idle worker survives Ctrl-C (the runs in progress take it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _interruptible() -> Any:
    try:
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    except ValueError:  # not the main thread (a Ray worker may run tasks elsewhere): nothing to set
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def execute_run(task: RunTask) -> dict[str, Any]:
    """Fly ``task`` and return its results row; never raises for a failed mission."""
    from flie_bt.mission_run import RunOptions, run

    root = Path(task.root)
    if Path(task.stop_file).exists():  # the campaign was stopped before this run began
        return {**base_row(task), "outcome": "not started", "complete": False}
    root.mkdir(parents=True, exist_ok=True)
    (root / "mission.yaml").write_text(task.mission_text, encoding="utf-8")
    (root / "world.yaml").write_text(task.world_text, encoding="utf-8")
    out = root / "run"
    if out.exists() and any(out.iterdir()):
        n = 1
        while (root / f"run.interrupted-{n}").exists():
            n += 1
        out.rename(root / f"run.interrupted-{n}")
    options = RunOptions(
        str(root / "mission.yaml"), str(out), display="none", no_plots=not task.plots, no_mcap=not task.mcap
    )
    wall0 = time.perf_counter()
    with (
        (root / "run.log").open("a", encoding="utf-8") as log,
        contextlib.redirect_stdout(log),
        contextlib.redirect_stderr(log),
        _interruptible(),
    ):
        log.write(f"=== attempt {task.attempt}: flie-bt {' '.join(options.command_line())}\n")
        log.flush()
        try:
            code = run(options)
        except KeyboardInterrupt:  # before or after the runner's own handling: the record is on disk
            code = 1
        except Exception as exc:  # a bug outside the runner's net: still a row, with the reason
            log.write(f"error: {type(exc).__name__}: {exc}\n")
            code = 2
    return row_from_run(out, base_row(task), code, time.perf_counter() - wall0)


def with_attempt(task: RunTask, attempt: int) -> RunTask:
    """The same run, numbered as its ``attempt``-th try."""
    return dataclasses.replace(task, attempt=attempt)
