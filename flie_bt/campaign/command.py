"""``flie-bt campaign CAMPAIGN.yaml``: check the file, pick the executor, run, say where the results are."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK, EXIT_INCOMPLETE, EXIT_BAD_INPUT = 0, 1, 2


def cmd_campaign(args: argparse.Namespace) -> int:
    """Exit 0 when every run of the matrix has a result, 1 when stopped early, 2 on a bad file."""
    from flie_bt.campaign.executors import LocalPool, RayExecutor
    from flie_bt.campaign.run import run_campaign
    from flie_bt.campaign.spec import check_campaign

    spec, errors = check_campaign(args.file)
    for error in errors:
        print(error.format(), file=sys.stderr)
    if spec is None:
        print(f"{args.file}: {len(errors)} error{'s' if len(errors) != 1 else ''}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.check:
        print(f"{args.file}: valid ({spec.size} runs)")
        return EXIT_OK
    if args.ray is not None:
        try:
            import ray  # noqa: F401
        except ImportError:
            print('error: --ray needs Ray: pip install -e ".[campaign]"', file=sys.stderr)
            return EXIT_BAD_INPUT
        executor = RayExecutor(args.ray or None, num_cpus=args.ray_cpus, memory_gb=args.ray_memory_gb)
    else:
        executor = LocalPool(args.jobs)
    out = Path(args.out) if args.out else Path("campaigns") / spec.name
    result = run_campaign(spec, out, executor, progress=not args.no_progress and sys.stderr.isatty())
    done = len(result.rows)
    complete = sum(bool(r.get("complete")) for r in result.rows)
    print(
        f"{args.file}: {done}/{result.planned} runs finished ({result.skipped} before), {complete} complete; "
        f"{out / 'results.csv'}, {out / 'summary.md'}, {out / 'plots'}"
    )
    return EXIT_OK if result.complete else EXIT_INCOMPLETE


def add_campaign_parser(sub: argparse._SubParsersAction) -> None:
    """``campaign`` under the ``flie-bt`` command."""
    from flie_bt.campaign.executors import default_jobs

    p = sub.add_parser(
        "campaign",
        help="fly a matrix of missions x worlds x seeds x faults",
        description="Fly every run of a campaign file (docs/campaigns.md), each into its own run directory "
        "under the campaign directory; finished runs are skipped when run again. Ctrl-C lets the runs in "
        "flight land and record. Exit 0 all runs finished, 1 stopped early, 2 bad input.",
    )
    p.add_argument("file", metavar="CAMPAIGN", help="campaign YAML file")
    p.add_argument("--out", metavar="DIR", help="campaign directory (default: campaigns/<name>)")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help=f"local worker processes (default {default_jobs()})",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: no ADDRESS starts or joins Ray on this machine; auto or HOST:PORT joins a cluster",
    )
    p.add_argument(
        "--ray-cpus", type=float, default=1.0, metavar="N", help="CPUs each run declares (default 1)"
    )
    p.add_argument("--ray-memory-gb", type=float, default=None, metavar="GB", help="memory each run declares")
    p.add_argument("--check", action="store_true", help="only check the campaign file")
    p.add_argument("--no-progress", action="store_true", help="a line per run instead of the progress bar")
    p.set_defaults(func=cmd_campaign)
