"""The ``flie-bt`` command: validate mission files, show their trees, run them on a backend.

::

    flie-bt validate FILE...                      exit 0 when every file is valid, else errors and exit 2
    flie-bt tree FILE [--format ascii|unicode|dot]
    flie-bt run FILE [--out DIR] [--display ascii|unicode|none] [--gui] [--realtime] [--seed N]
                     [--live [PORT]]              also serve run.mcap's channels to Foxglove live
    flie-bt report RUN_DIR [--no-plots] [--rebuild-mcap]
                                                  rebuild a run directory's report, print its summary
    flie-bt behaviours [NAME...]                  what a mission may use, with parameters
    flie-bt vehicle-sim --world WORLD [--mavlink ADDRESS] [--channel HOST:PORT] [--free-run]
                                                  the loopback MAVLink flight controller (docs/vehicle.md)
    flie-bt world generate --seed N [--family F ...] [-o FILE]   a generated world (docs/worlds.md)
    flie-bt campaign CAMPAIGN.yaml [--out DIR] [--jobs N | --ray [ADDRESS]]   docs/campaigns.md

``run`` exit codes: 0 the mission completed, 1 it failed (or was interrupted, ran out of time, or a
behaviour raised mid-run), 2 bad input (invalid file, unavailable backend, a non-empty ``--out``).
Ctrl-C (or SIGTERM) stops the tree, holds the current pose, lands and saves what was recorded.

Every run records into a run directory (``--out DIR``, else ``runs/<UTC yyyymmdd-hhmmss>-<mission>``
with ``-2``, ``-3``... when that exists): telemetry.csv, tree.log, cloud.ply, shape.ply/.stl,
summary.json, plots/ (docs/report.md). A run never overwrites another: an ``--out`` that exists and is
not empty is refused. ``flie-bt report RUN_DIR`` rebuilds the derived files (also of a killed run).
See docs/runs.md.

Every run also writes ``run.mcap`` for Foxglove (``--live`` serves the same channels while it flies);
``report`` rebuilds it from the files for runs made before (docs/recording.md).

The run loop is :func:`flie_bt.runner.run_mission`; :func:`flie_bt.mission_run.run` builds the backend a
mission names and the run directory around it (a campaign worker calls it too).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from flie_bt import mission_run
from flie_bt.live_view import render_tree
from flie_bt.mission_run import EXIT_BAD_INPUT, RunOptions, load_or_report, print_problems
from flie_bt.runner import EXIT_OK
from flie_bt.trees import MissionErrors, check_mission
from flie_bt.trees.registry import default_registry, is_required


# ---------------------------------------------------------------------------------------------- commands
def cmd_validate(args: argparse.Namespace) -> int:
    """Check each file; print every error; exit 2 if any file has one."""
    status = EXIT_OK
    registry = default_registry()
    for path in args.files:
        mission, errors, warnings = check_mission(path, registry)
        print_problems(errors, warnings, sys.stderr)
        if errors:
            n = len(errors)
            print(f"{path}: {n} error{'s' if n != 1 else ''}", file=sys.stderr)
            status = EXIT_BAD_INPUT
        elif not args.quiet:
            assert mission is not None
            nodes = sum(1 for _ in mission.root.iterate())
            print(f"{path}: valid ({nodes} nodes, backend {mission.backend.get('type')})")
    return status


def cmd_tree(args: argparse.Namespace) -> int:
    """Print the mission's static tree."""
    mission = load_or_report(args.file)
    if mission is None:
        return EXIT_BAD_INPUT
    sys.stdout.write(render_tree(mission.root, args.format).rstrip("\n") + "\n")
    return EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    """Run the mission on its backend, recording into the run directory (flie_bt.mission_run)."""
    return mission_run.run(
        RunOptions(**{f.name: getattr(args, f.name) for f in dataclasses.fields(RunOptions)})
    )


def cmd_report(args: argparse.Namespace) -> int:
    """Rebuild a run directory's derived files from its recorded ones and print the summary."""
    from flie_bt.report.summary import RUN_INFO, TELEMETRY, format_summary, rebuild_summary

    run = Path(args.run_dir)
    if not run.is_dir():
        print(
            f"error: {run} is not a directory (expected a run directory from `flie-bt run`)", file=sys.stderr
        )
        return EXIT_BAD_INPUT
    missing = [name for name in (RUN_INFO, TELEMETRY) if not (run / name).is_file()]
    if missing:  # both are written when a run starts, so even a killed run has them
        print(f"error: {run} is not a run directory: it has no {' or '.join(missing)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        summary = rebuild_summary(run, write=True, plots=not args.no_plots)
    except (ValueError, KeyError, OSError) as exc:  # a malformed telemetry line, run.json, truth.npz...
        print(f"error: cannot rebuild the report of {run}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(format_summary(summary))
    print(f"{run}: summary.json, shape.ply" + ("" if args.no_plots else ", plots/") + " rewritten")
    return _report_mcap(run, args.rebuild_mcap)


def _report_mcap(run: Path, rebuild: bool) -> int:
    """Write run.mcap from the recorded files when the run has none (or ``rebuild``: replace it)."""
    from flie_bt.report.mcap_rebuild import rebuild_mcap
    from flie_bt.report.mcap_sink import MCAP_FILE

    path = run / MCAP_FILE
    if path.exists() and not rebuild:
        print(f"{path} exists, kept (--rebuild-mcap replaces it with one rebuilt from the files)")
        return EXIT_OK
    path.unlink(missing_ok=True)
    try:
        sink = rebuild_mcap(run)
    except (ValueError, KeyError, OSError) as exc:
        print(f"error: cannot rebuild {path}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path} rebuilt from the recorded files ({sum(sink.counts.values())} messages, no camera frames)")
    return EXIT_OK


def cmd_behaviours(args: argparse.Namespace) -> int:
    """List what a mission may name, with declared parameters."""
    registry = default_registry()
    names = args.names or registry.names()
    status = EXIT_OK
    for name in names:
        try:
            node_type = registry.get(name)
        except Exception as exc:
            print(f"{name}: unknown ({exc})", file=sys.stderr)
            status = EXIT_BAD_INPUT
            continue
        print(f"{node_type.name}  [{node_type.origin}]  {node_type.doc}")
        if args.names:
            for p in node_type.parameters:
                default = "required" if is_required(p) else repr(getattr(p, "default", None))
                expected = getattr(p, "expected", "")
                doc = getattr(p, "doc", "")
                print(f"    {p.name}: {expected} (default {default}) {doc}".rstrip())
    return status


def cmd_vehicle_sim(args: argparse.Namespace) -> int:
    """Run the loopback flight controller until Ctrl-C."""
    from flie_bt.vehicle_sim.__main__ import main as vehicle_sim_main

    return vehicle_sim_main(args=args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (one sub-command each; ``--help`` on all of them)."""
    parser = argparse.ArgumentParser(
        prog="flie-bt",
        description="First-Look Inspect-Explore missions as py_trees behaviour trees.",
        epilog="Mission format: docs/missions.md. Exit codes: 0 ok, 1 mission failed, 2 bad input.",
    )
    from flie_bt import __version__

    parser.add_argument("--version", action="version", version=f"flie-bt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "validate",
        help="check mission files",
        description="Check mission files: exit 0 if all "
        "are valid, otherwise print every error (file:line:col: key path: ...) and exit 2.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="mission YAML files")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("tree", help="print a mission's tree", description="Print the mission's static tree.")
    p.add_argument("file", metavar="FILE", help="mission YAML file")
    p.add_argument("--format", choices=("ascii", "unicode", "dot"), default="ascii", help="default: ascii")
    p.set_defaults(func=cmd_tree)

    p = sub.add_parser(
        "run",
        help="run a mission on its backend",
        description="Run the mission on the backend its file names, showing the tree whenever its status "
        "changes. Ctrl-C holds, lands and saves. Exit 0 complete, 1 failed/interrupted, 2 bad input.",
    )
    p.add_argument("file", metavar="FILE", help="mission YAML file")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="run directory, new or empty (default: runs/<UTC time>-<mission>); see docs/report.md",
    )
    p.add_argument("--display", choices=("ascii", "unicode", "none"), default="ascii", help="default: ascii")
    p.add_argument("--gui", action="store_true", help="open the simulator's GUI (pybullet)")
    p.add_argument("--realtime", action="store_true", help="pace the run on the wall clock")
    p.add_argument("--seed", type=int, default=None, metavar="N", help="random seed (overrides backend.seed)")
    p.add_argument("--tick-period", type=float, default=None, metavar="S", help="backend seconds per tick")
    p.add_argument("--max-time", type=float, default=None, metavar="S", help="mission time limit (s)")
    p.add_argument("--no-plots", action="store_true", help="do not draw plots/*.png at the end")
    p.add_argument(
        "--no-mcap", action="store_true", help="do not write run.mcap (campaigns: ~30 MB a mission saved)"
    )
    p.add_argument(
        "--live",
        type=int,
        nargs="?",
        const=8765,
        default=None,
        metavar="PORT",
        help="serve the run.mcap channels live on ws://127.0.0.1:PORT for Foxglove (default 8765; 0: any "
        "free port); without a PORT, put it after FILE",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "report",
        help="rebuild a run directory's report",
        description="Rebuild the cloud, alpha shape, plots and summary.json of a run directory from its "
        "recorded files (also for a run that was killed) and print the summary. Exit 2 if RUN_DIR is not "
        "a run directory.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by `flie-bt run`")
    p.add_argument("--no-plots", action="store_true", help="do not redraw plots/*.png")
    p.add_argument(
        "--rebuild-mcap",
        action="store_true",
        help="replace run.mcap by one rebuilt from the files (without camera frames; docs/recording.md)",
    )
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "behaviours",
        help="list the behaviours a mission may use",
        description="List the behaviours a mission may name; with names, also their parameters.",
    )
    p.add_argument("names", nargs="*", metavar="NAME", help="show these behaviours' parameters")
    p.set_defaults(func=cmd_behaviours)

    from flie_bt.vehicle_sim.__main__ import build_parser as vehicle_sim_arguments

    p = sub.add_parser(
        "vehicle-sim",
        help="run the loopback MAVLink flight controller (PX4 rules, the PyBullet vehicle)",
        description="A loopback PX4 flight controller: the PyBullet vehicle behind MAVLink, with the "
        "simulated camera on a side channel. Protocol conformance, not a flight test (docs/vehicle.md).",
    )
    vehicle_sim_arguments(p)
    p.set_defaults(func=cmd_vehicle_sim)

    from flie_bt.campaign.command import add_campaign_parser
    from flie_bt.worldgen.command import add_world_parser

    add_world_parser(sub)
    add_campaign_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flie-bt`` console script."""
    if os.environ.get("NO_COLOR"):
        os.environ.setdefault("PY_TREES_DISABLE_COLORS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except MissionErrors as exc:  # pragma: no cover - commands report errors themselves
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # `flie-bt tree x | head`
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
