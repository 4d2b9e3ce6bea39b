"""A pytest plugin: with ``FLIE_BT_NO_SKIPS=1`` (set by .ci/run) a skipped test fails the run.

Why: a skip reads as green. On CI's machine every optional system library is installed, so every test
must run there; a skip means an install step went missing. Skip reasons are printed by ``-rs``
(pyproject.toml's addopts), on every machine.
"""

from __future__ import annotations

import os

import pytest

NO_SKIPS = "FLIE_BT_NO_SKIPS"


@pytest.hookimpl(tryfirst=True)  # before the terminal reporter prints its summary line
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if os.environ.get(NO_SKIPS) != "1" or hasattr(session.config, "workerinput"):  # xdist workers: no
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter is not None else []
    if skipped:
        reporter.write_sep(
            "=",
            f"{NO_SKIPS}=1: {len(skipped)} test(s) skipped on a machine that should run them all",
            red=True,
        )
        for report in skipped:
            reporter.write_line(f"  {report.nodeid}: {report.longrepr[-1] if report.longrepr else ''}")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
