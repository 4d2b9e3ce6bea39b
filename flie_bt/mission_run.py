"""One mission run into its run directory: what ``flie-bt run`` does and what a campaign worker does.

It builds the backend a mission names (:func:`backend_config`, :func:`make_backend`), picks the run
directory (:func:`run_directory`), records into it (flie_bt.run_record, run.mcap) and ticks the tree with
:func:`flie_bt.runner.run_mission`; :func:`run` prints what the command prints and returns its exit code.
It sits below both callers, flie_bt.cli and flie_bt.campaign, so neither imports the other to fly a run.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import IO, Any

from flie_bt.config.backends import backend_type
from flie_bt.runner import EXIT_FAILED, run_mission
from flie_bt.trees import MissionErrors, check_mission
from flie_bt.trees.loader import Mission

EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class RunOptions:
    """The ``flie-bt run`` arguments (same names, same defaults as its options)."""

    file: str
    out: str | None = None
    display: str = "ascii"
    gui: bool = False
    realtime: bool = False
    seed: int | None = None
    tick_period: float | None = None
    max_time: float | None = None
    no_plots: bool = False
    no_mcap: bool = False
    live: int | None = None

    def command_line(self) -> list[str]:
        """The ``flie-bt run`` arguments that ask for this run (options at their default left out)."""
        args = ["run", self.file]
        for option in fields(self)[1:]:
            value = getattr(self, option.name)
            if value != option.default:
                flag = "--" + option.name.replace("_", "-")
                args += [flag] if value is True else [flag, str(value)]
        return args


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


# ------------------------------------------------------------------------------------------ the run
def print_problems(errors: Sequence[Any], warnings: Sequence[Any], stream: IO[str]) -> None:
    for warning in warnings:
        stream.write(warning.format().replace(": error: ", ": warning: ", 1) + "\n")
    for error in errors:
        stream.write(error.format() + "\n")


def load_or_report(path: str) -> Mission | None:
    mission, errors, warnings = check_mission(path)
    print_problems(errors, warnings, sys.stderr)
    if errors or mission is None:
        print(f"{path}: {len(errors)} error{'s' if len(errors) != 1 else ''}", file=sys.stderr)
        return None
    return mission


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


def _run_info(args: RunOptions, mission: Mission, config: BackendConfig) -> dict[str, Any]:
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


def run(args: RunOptions) -> int:
    """Run the mission on its backend, recording into the run directory; the exit code is the outcome.

    Errors go to stderr, the summary and the outcome line to stdout, as ``flie-bt run`` shows them.
    """
    from flie_bt.report.mcap_sink import MCAP_FILE, McapSink
    from flie_bt.report.summary import format_summary
    from flie_bt.run_record import BlackboardRecorder

    mission = load_or_report(args.file)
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
