"""Running a campaign: the matrix minus what is already done, on an executor, with a progress bar.

The campaign directory holds ``campaign.yaml`` (a copy of the file), ``results.jsonl`` (one line per
finished run, appended as it finishes), ``results.csv``, ``summary.md``, ``plots/`` and ``runs/<id>/``
(each run's mission, world, log and run directory). Run again on the same directory, a campaign flies
only the runs without a row (resumable). Ctrl-C (or SIGTERM) starts no new run, lets the runs in flight
land and record (outcome ``interrupted``: flown again next time), then writes the table and summary of
what finished.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

from flie_bt.campaign.matrix import STOP_FILE, RunTask, build_tasks
from flie_bt.campaign.report import PLOTS_DIR, SUMMARY_MD, summary_markdown, write_plots
from flie_bt.campaign.results import RESULTS_CSV, RESULTS_JSONL, UNFINISHED, append_row, read_rows, write_csv
from flie_bt.campaign.spec import CampaignSpec


class Executor(Protocol):
    """What runs the tasks (flie_bt.campaign.executors)."""

    def execute(self, tasks: list[RunTask], on_row: Any) -> None: ...

    def stop(self, interrupt_running: bool = False) -> None: ...


@dataclass
class CampaignResult:
    """What a campaign invocation did."""

    out: Path
    planned: int
    rows: list[dict[str, Any]] = field(default_factory=list)  # finished, in matrix order
    skipped: int = 0  # finished before this invocation
    stopped: bool = False

    @property
    def complete(self) -> bool:
        """Every run of the matrix has a row."""
        return len(self.rows) == self.planned


def _progress(total: int, done: int, enabled: bool) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    progress = Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[counts]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=not enabled,
    )
    task = progress.add_task("campaign", total=total, completed=done, counts="")
    return progress, task


@contextlib.contextmanager
def _stop_on_signals(stop: Any) -> Iterator[None]:
    """SIGINT/SIGTERM call ``stop`` instead of raising in the middle of the bookkeeping."""
    handlers = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, lambda signum, _frame: stop(signum))
    except ValueError:  # not the main thread: Ctrl-C cannot reach us here anyway
        pass
    try:
        yield
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    executor: Executor,
    *,
    progress: bool = True,
    stream: IO[str] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignResult:
    """Fly every run of ``spec`` that ``out`` has no row for; write the table, summary and plots.

    Each finished row is printed (one line on ``stream``, or above the progress bar), or given to
    ``on_row`` instead once it is recorded."""
    stream = stream if stream is not None else sys.stdout
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if spec.path.resolve() != (out / "campaign.yaml").resolve():
        shutil.copyfile(spec.path, out / "campaign.yaml")
    stop_path = out / STOP_FILE
    stop_path.unlink(missing_ok=True)
    tasks = build_tasks(spec, out)
    order = {t.run_id: i for i, t in enumerate(tasks)}
    finished = {k: v for k, v in read_rows(out / RESULTS_JSONL).items() if k in order}
    todo = [t for t in tasks if t.run_id not in finished]
    result = CampaignResult(out, len(tasks), skipped=len(finished))
    counts: Counter[str] = Counter(("complete" if r.get("complete") else "failed") for r in finished.values())
    bar, bar_task = _progress(len(tasks), len(finished), progress and bool(todo))

    def stop(signum: int = signal.SIGINT) -> None:
        if not result.stopped:
            result.stopped = True
            stop_path.touch()
            bar.console.print(
                "stopping: no new runs; the runs in flight land and record (Ctrl-C again is ignored)"
            )
            # Ctrl-C reached the pool's workers from the terminal; SIGTERM reached only this process
            executor.stop(interrupt_running=signum != signal.SIGINT)

    def record(row: dict[str, Any]) -> None:
        if row.get("outcome") in UNFINISHED:
            return
        append_row(out / RESULTS_JSONL, row)
        finished[row["run_id"]] = row
        counts["complete" if row.get("complete") else "failed"] += 1
        bar.update(bar_task, advance=1, counts=f"{counts['complete']} complete, {counts['failed']} not")
        line = (
            f"{row['run_id']}: {row['outcome']}"
            + (f" ({row['failure_reason']})" if row.get("failure_reason") else "")
            + f", coverage {row.get('coverage')}, {row.get('wall_time_s')} s"
        )
        if on_row is not None:
            on_row(row)
        elif progress:
            bar.console.print(line, markup=False, highlight=False)
        else:
            stream.write(line + "\n")
            stream.flush()
        write_csv(out / RESULTS_CSV, sorted(finished.values(), key=lambda r: order[r["run_id"]]))

    with bar, _stop_on_signals(stop):
        if todo:
            executor.execute(todo, record)
    stop_path.unlink(missing_ok=True)
    result.rows = sorted(finished.values(), key=lambda r: order[r["run_id"]])
    write_csv(out / RESULTS_CSV, result.rows)
    (out / SUMMARY_MD).write_text(summary_markdown(spec.name, result.rows, len(tasks)), encoding="utf-8")
    write_plots(result.rows, out / PLOTS_DIR)
    return result
