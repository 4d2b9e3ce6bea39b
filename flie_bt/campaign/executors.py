"""Where a campaign's runs are flown: a local process pool, or Ray tasks on a cluster.

Both take the tasks and a callback, call it with each row as its run finishes (in finishing order), and
fly a run again once when the worker that flew it died (a crash of the simulator's C code, a node lost):
the row then has ``attempts: 2`` and the first failure in ``worker_failures``; a second death gives the
row ``outcome: worker failed``. A mission that fails is a result, not a worker failure.

``stop()`` (on Ctrl-C) keeps runs that have not begun from beginning (the stop file, and cancelling what
is still queued) and lets the runs in flight land: in the pool they take the terminal's SIGINT
themselves; on Ray they are cancelled, which raises KeyboardInterrupt inside the task, the same thing.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from flie_bt.campaign.execute import base_row, execute_run, ignore_sigint, with_attempt
from flie_bt.campaign.matrix import RunTask

OnRow = Callable[[dict[str, Any]], None]
RunFn = Callable[[RunTask], dict[str, Any]]
MAX_ATTEMPTS = 2


def worker_failed_row(task: RunTask, failures: list[str]) -> dict[str, Any]:
    """The row of a run whose worker died on every attempt."""
    return {
        **base_row(task),
        "outcome": "worker failed",
        "complete": False,
        "failure_reason": failures[-1],
        "worker_failures": " | ".join(failures),
    }


def _note(row: dict[str, Any], failures: list[str]) -> dict[str, Any]:
    if failures:
        row = {**row, "worker_failures": " | ".join(failures)}
    return row


def default_jobs() -> int:
    """The core count this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _begin(run: RunFn, task: RunTask) -> dict[str, Any]:
    """What a pool worker calls: mark the attempt begun (so that when the pool breaks, the runs it had
    not begun are not counted as failed attempts), then fly it."""
    _begun(task).parent.mkdir(parents=True, exist_ok=True)
    _begun(task).touch()
    return run(task)


def _begun(task: RunTask) -> Path:
    return Path(task.root) / f".attempt-{task.attempt}"


class LocalPool:
    """A pool of ``jobs`` worker processes (spawned: none inherits the campaign process's state)."""

    def __init__(self, jobs: int | None = None, run: RunFn = execute_run) -> None:
        self.jobs = max(1, int(jobs or default_jobs()))
        self.run = run
        self._stopping = False
        self._pending: dict[Future, RunTask] = {}

    def execute(self, tasks: Sequence[RunTask], on_row: OnRow) -> None:
        failures: dict[str, list[str]] = {t.run_id: [] for t in tasks}
        queue = list(tasks)
        while queue and not self._stopping:
            retry: list[RunTask] = []
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(self.jobs, mp_context=context, initializer=ignore_sigint) as pool:
                self._pending = {pool.submit(_begin, self.run, t): t for t in queue}
                while self._pending:
                    try:
                        done, _ = wait(list(self._pending), return_when=FIRST_COMPLETED)
                    except KeyboardInterrupt:
                        self.stop()
                        continue
                    for future in done:
                        task = self._pending.pop(future)
                        if future.cancelled():
                            continue
                        exc = future.exception()
                        if exc is None:
                            on_row(_note(future.result(), failures[task.run_id]))
                            continue
                        if isinstance(exc, BrokenProcessPool) and not _begun(task).exists():
                            retry.append(task)  # queued when another run's worker died: not an attempt
                            continue
                        failures[task.run_id].append(f"{type(exc).__name__}: {exc}")
                        if isinstance(exc, BrokenProcessPool) and task.attempt < MAX_ATTEMPTS:
                            retry.append(with_attempt(task, task.attempt + 1))
                        else:
                            on_row(worker_failed_row(task, failures[task.run_id]))
            queue = retry  # a dead worker breaks the whole pool: a new one flies what it took down

    def stop(self, interrupt_running: bool = False) -> None:
        """Begin no new run; the runs in flight land. After Ctrl-C they took the terminal's SIGINT
        themselves; ``interrupt_running`` (SIGTERM reached only this process) sends it to them."""
        self._stopping = True
        for future in list(self._pending):
            future.cancel()
        if interrupt_running:
            for worker in multiprocessing.active_children():
                with contextlib.suppress(OSError):
                    os.kill(worker.pid, signal.SIGINT)


class RayExecutor:
    """Each run a Ray task declaring ``num_cpus`` (and ``memory_gb``), results taken as they finish.

    ``address``: None starts (or joins) a Ray instance on this machine; ``auto`` or ``HOST:PORT`` (or
    ``ray://HOST:PORT``) joins a cluster. Every node needs flie-bt installed, and the campaign directory
    must be on a file system the nodes share for the run directories to land there (the rows come back
    with the task results either way).
    """

    def __init__(
        self,
        address: str | None = None,
        num_cpus: float = 1.0,
        memory_gb: float | None = None,
        run: RunFn = execute_run,
        init_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.memory_gb = memory_gb
        self.run = run
        self.init_kwargs = dict(init_kwargs or {})
        self._stopping = False
        self._refs: dict[Any, RunTask] = {}

    def _remote(self) -> Any:
        import ray

        options: dict[str, Any] = {"num_cpus": self.num_cpus, "max_retries": 0}
        if self.memory_gb:
            options["memory"] = int(self.memory_gb * 2**30)
        return ray.remote(**options)(self.run)

    def execute(self, tasks: Sequence[RunTask], on_row: OnRow) -> None:
        import ray

        started_here = not ray.is_initialized()
        if started_here:
            ray.init(address=self.address, log_to_driver=False, **self.init_kwargs)
        remote = self._remote()
        failures: dict[str, list[str]] = {t.run_id: [] for t in tasks}
        try:
            self._refs = {remote.remote(t): t for t in tasks}
            while self._refs:
                try:
                    ready, _ = ray.wait(list(self._refs), num_returns=1)
                except KeyboardInterrupt:
                    self.stop()
                    continue
                for ref in ready:
                    task = self._refs.pop(ref)
                    try:
                        row = ray.get(ref)
                    except KeyboardInterrupt:
                        self.stop()
                        self._refs[ref] = task
                        continue
                    except Exception as exc:  # the worker died or the task was cancelled
                        if self._stopping:
                            continue  # stopped: its run directory says how far it got
                        failures[task.run_id].append(f"{type(exc).__name__}: {str(exc).splitlines()[0]:.300}")
                        if task.attempt < MAX_ATTEMPTS:
                            again = with_attempt(task, task.attempt + 1)
                            self._refs[remote.remote(again)] = again
                        else:
                            on_row(worker_failed_row(task, failures[task.run_id]))
                        continue
                    on_row(_note(row, failures[task.run_id]))
        finally:
            if started_here:
                ray.shutdown()

    def stop(self, interrupt_running: bool = True) -> None:
        """Begin no new run; cancel the queued ones; interrupt the running ones (they land): Ray's
        workers do not take the terminal's signals, so they are always interrupted."""
        import ray

        if self._stopping:
            return
        self._stopping = True
        for ref in list(self._refs):
            with contextlib.suppress(Exception):  # already finished
                ray.cancel(ref, force=False)
