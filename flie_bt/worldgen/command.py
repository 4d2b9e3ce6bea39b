"""``flie-bt world generate``: write a generated world file (the command's argument parsing and output)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flie_bt.worldgen.names import FAMILY_NAMES, MAX_SEED  # the generator itself loads on use

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def cmd_world_generate(args: argparse.Namespace) -> int:
    """Generate, check with the world loader, write to ``-o`` (or stdout)."""
    from flie_bt.backends.pybullet.world import world_from_text
    from flie_bt.config.errors import MissionErrors
    from flie_bt.worldgen.generate import UnknownFamilyError, generate_world, world_yaml

    try:
        data = generate_world(args.seed, args.family or None, args.structures)
    except (UnknownFamilyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    text = world_yaml(data)
    try:
        world_from_text(text, args.output or "<generated>")
    except MissionErrors as exc:  # pragma: no cover - the property tests keep this from happening
        print(f"internal error: the generated world does not load:\n{exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text, encoding="utf-8")
        names = ", ".join(s["name"] for s in data["structures"])
        print(f"{args.output}: world {data['name']} ({names})")
    return EXIT_OK


def add_world_parser(sub: argparse._SubParsersAction) -> None:
    """``world generate`` under the ``flie-bt`` command."""
    world = sub.add_parser("world", help="generate world files", description="World files (docs/worlds.md).")
    actions = world.add_subparsers(dest="world_command", required=True, metavar="ACTION")
    p = actions.add_parser(
        "generate",
        help="write a generated world",
        description="Write a world of 1-3 generated structures; the same seed and families give the "
        f"same file. Families: {', '.join(FAMILY_NAMES)}.",
    )
    p.add_argument("--seed", type=int, required=True, metavar="N", help=f"0..{MAX_SEED}")
    p.add_argument(
        "--family",
        action="append",
        metavar="F",
        help="draw structures from this family (repeatable; default all)",
    )
    p.add_argument(
        "--structures", type=int, choices=(1, 2, 3), default=None, help="how many (default: drawn)"
    )
    p.add_argument("-o", "--output", metavar="FILE", help="world YAML to write (default: stdout)")
    p.set_defaults(func=cmd_world_generate)
