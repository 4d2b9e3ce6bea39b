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

The run loop is :func:`flie_bt.runner.run_mission`; this module builds the backend a mission names
(:func:`backend_config`, :func:`make_backend`) and the run directory around it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from flie_bt.config.backends import backend_type
from flie_bt.live_view import render_tree
from flie_bt.runner import EXIT_FAILED, EXIT_OK, run_mission
from flie_bt.trees import MissionErrors, check_mission
from flie_bt.trees.loader import Mission
from flie_bt.trees.registry import default_registry, is_required

EXIT_BAD_INPUT = 2


# ------------------------------------------------------------------------------------------------ backends
@dataclass(frozen=True)
class BackendConfig:
    """What a backend factory receives: the checked ``backend:``, ``vehicle:`` and ``camera:`` sections.

    ``options`` is the ``backend:`` section without ``type`` (defaults filled, ``world`` made absolute);
    ``vehicle``/``camera`` hold only the keys the file gives (a backend applies its own defaults);
    ``seed``, ``gui`` and ``realtime`` are the file's values overridden by the command line.
    """

    type: str
    options: dict[str, Any]
    vehicle: dict[str, Any]
    camera: dict[str, Any]
    base_dir: Path
    seed: int = 0
    gui: bool = False
    realtime: bool = False
    raw: dict[str, Any] = field(default_factory=dict)  # the sections as written (with marks)
    faults: dict[str, Any] = field(default_factory=dict)  # the checked faults: section (flie_bt.faults)
    safety: dict[str, Any] = field(default_factory=dict)  # the checked safety: section (flie_bt.safety)


class BackendUnavailableError(RuntimeError):
    """The named backend cannot be built here (not installed, failed to import, bad options)."""


def backend_config(
    mission: Mission, seed: int | None = None, gui: bool | None = None, realtime: bool | None = None
) -> BackendConfig:
    """The factory input for ``mission``, with command-line overrides applied."""
    options = {k: v for k, v in mission.backend.items() if k != "type"}
    if isinstance(options.get("world"), str):
        options["world"] = str((mission.base_dir / options["world"]).resolve())
    return BackendConfig(
        type=str(mission.backend.get("type", "")),
        options=options,
        vehicle=dict(mission.vehicle),
        camera=dict(mission.camera),
        base_dir=mission.base_dir,
        seed=int(seed if seed is not None else options.get("seed", 0)),
        gui=bool(gui if gui is not None else options.get("gui", False)),
        realtime=bool(realtime if realtime is not None else options.get("realtime", False)),
        raw=dict(mission.raw),
        faults=dict(mission.faults),
        safety=dict(mission.safety),
    )


def make_backend(config: BackendConfig) -> Any:
    """Build the backend ``config.type`` names (its type's factory, flie_bt.config.backends); imported
    only now, so tree never needs it.

    Raises:
        BackendUnavailableError: with the reason (``backend 'pybullet' is not available: ...``).
    """
    try:
        kind = backend_type(config.type)
        if kind is None:
            raise BackendUnavailableError(f"no backend called '{config.type}'")
        return kind.factory(config)
    except BackendUnavailableError as exc:
        raise BackendUnavailableError(f"backend '{config.type}' is not available: {exc}") from exc
    except MissionErrors:
        raise
    except Exception as exc:
        raise BackendUnavailableError(
            f"backend '{config.type}' is not available: {type(exc).__name__}: {exc}"
        ) from exc


# ---------------------------------------------------------------------------------------------- commands
def _print_problems(errors: Sequence[Any], warnings: Sequence[Any], stream: IO[str]) -> None:
    for warning in warnings:
        stream.write(warning.format().replace(": error: ", ": warning: ", 1) + "\n")
    for error in errors:
        stream.write(error.format() + "\n")


def cmd_validate(args: argparse.Namespace) -> int:
    """Check each file; print every error; exit 2 if any file has one."""
    status = EXIT_OK
    registry = default_registry()
    for path in args.files:
        mission, errors, warnings = check_mission(path, registry)
        _print_problems(errors, warnings, sys.stderr)
        if errors:
            n = len(errors)
            print(f"{path}: {n} error{'s' if n != 1 else ''}", file=sys.stderr)
            status = EXIT_BAD_INPUT
        elif not args.quiet:
            assert mission is not None
            nodes = sum(1 for _ in mission.root.iterate())
            print(f"{path}: valid ({nodes} nodes, backend {mission.backend.get('type')})")
    return status


def _load_or_report(path: str) -> Mission | None:
    mission, errors, warnings = check_mission(path)
    _print_problems(errors, warnings, sys.stderr)
    if errors or mission is None:
        print(f"{path}: {len(errors)} error{'s' if len(errors) != 1 else ''}", file=sys.stderr)
        return None
    return mission


def cmd_tree(args: argparse.Namespace) -> int:
    """Print the mission's static tree."""
    mission = _load_or_report(args.file)
    if mission is None:
        return EXIT_BAD_INPUT
    sys.stdout.write(render_tree(mission.root, args.format).rstrip("\n") + "\n")
    return EXIT_OK


def run_directory(out: str | None, mission_name: str, base: str | os.PathLike[str] = "runs") -> Path:
    """Where a run records: ``out`` when it is new or empty, else a fresh timestamped directory.

    The default is ``<base>/<UTC yyyymmdd-hhmmss>-<mission>``, with ``-2``, ``-3``... appended when that
    name is taken (two runs in one second), so a rerun never writes into an earlier run's directory.

    Raises:
        FileExistsError: ``out`` exists and is not an empty directory.
    """
    from flie_bt.report.run_dir import default_run_dir

    if out is not None:
        path = Path(out)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            what = "is not a directory" if not path.is_dir() else "exists and is not empty"
            raise FileExistsError(
                f"run directory {path} {what}; a run never overwrites another: pick a new --out"
            )
        return path
    first = default_run_dir(mission_name, base)
    path, n = first, 1
    while path.exists():
        n += 1
        path = first.with_name(f"{first.name}-{n}")
    return path


def _run_info(args: argparse.Namespace, mission: Mission, config: BackendConfig) -> dict[str, Any]:
    from flie_bt import __version__

    world = config.options.get("world")
    return {
        "mission": str(args.file),
        "mission_name": mission.root.name,
        "world": str(world) if world is not None else None,
        "backend": config.type,
        "seed": config.seed,
        "tick_period": float(args.tick_period or mission.backend.get("tick_period", 0.05)),
        "flie_bt_version": __version__,
        "argv": list(sys.argv),
    }


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Any:
    """SIGTERM (``kill``, a CI timeout) stops the run like Ctrl-C: hold, land, save."""
    import signal

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread (tests calling main() from a thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def cmd_run(args: argparse.Namespace) -> int:
    """Run the mission on its backend, recording into the run directory; the exit code is the outcome."""
    from flie_bt.report.mcap_sink import MCAP_FILE, McapSink
    from flie_bt.report.summary import format_summary
    from flie_bt.run_record import BlackboardRecorder

    mission = _load_or_report(args.file)
    if mission is None:
        return EXIT_BAD_INPUT
    name = mission.root.name or Path(args.file).stem
    try:
        out = run_directory(args.out, name)
    except FileExistsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    config = backend_config(mission, seed=args.seed, gui=args.gui or None, realtime=args.realtime or None)
    try:
        backend = make_backend(config)
    except BackendUnavailableError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MissionErrors as exc:  # the backend found bad options
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    out.mkdir(parents=True, exist_ok=True)
    tree_log = out / "tree.log"
    if args.no_mcap and args.live is not None:
        print("error: --live serves run.mcap's channels: it cannot go with --no-mcap", file=sys.stderr)
        return EXIT_BAD_INPUT
    subscribers: list[McapSink] = []
    if not args.no_mcap:
        try:
            sink = McapSink(out / MCAP_FILE, live_port=args.live)
        except Exception as exc:  # the live port is taken, the directory is not writable...
            print(f"error: cannot start the recording ({out / MCAP_FILE}, --live): {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if sink.live_url is not None:
            print(f"live: {sink.live_url} (Foxglove: Open connection > Foxglove WebSocket)", file=sys.stderr)
        subscribers.append(sink)
    recorder = BlackboardRecorder(
        out, _run_info(args, mission, config), plots=not args.no_plots, subscribers=subscribers
    )
    try:
        with _sigterm_as_interrupt():
            if isinstance(mission.backend.get("ros2"), dict) and mission.backend["ros2"].get("publish"):
                from flie_bt.ros2.hook import with_mission_out  # mission out on ROS 2 (docs/vehicle.md)

                recorder = with_mission_out(recorder, mission.backend)
            result = run_mission(
                mission,
                backend,
                display=args.display,
                tree_log=tree_log,
                recorder=recorder,
                tick_period=args.tick_period,
                max_time=args.max_time,
                realtime=config.realtime,
            )
    except KeyboardInterrupt:  # during setup, before the tick loop could handle it
        print("interrupted before the mission started", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # setup failed, or a behaviour broke mid-run (the recorder saved what it had)
        print(f"error: the mission could not run: {type(exc).__name__}: {exc}", file=sys.stderr)
        if recorder.summary is not None:
            print(f"run directory {out} (outcome 'error')", file=sys.stderr)
        return EXIT_BAD_INPUT if recorder.rec is None else EXIT_FAILED
    finally:
        with contextlib.suppress(Exception):
            backend.close()
        for sink in subscribers:
            sink.close()  # already closed at the end of the run, unless it failed to start
    for message in result.messages:
        print(message, file=sys.stderr)
    if recorder.summary is not None and args.display != "none":
        print(format_summary(recorder.summary))
    print(
        f"{args.file}: {result.outcome} ({result.status.value}) "
        f"after {result.time:.2f} s, {result.ticks} ticks; run directory {out}"
    )
    return result.exit_code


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
