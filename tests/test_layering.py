"""flie_bt's package graph: every import runs down one layer order (DESIGN.md §1, §1a; issue 14).

The imports are read from the source (all of them, also those inside functions: a lazy import is still
an arrow), per package: a top-level module is a package of its own. A package may import its own
modules and those of the layers below it, never a package of its own layer or above, so the graph has
no cycle and two packages in one layer know nothing of each other (the behaviours and the backends
meet only in flie_bt.platform).
"""

from __future__ import annotations

import ast
import collections
import graphlib
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "flie_bt"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("__init__", "angles", "boxes", "config", "faults", "keys", "native", "quiet"),  # nothing of flie_bt
    ("control", "perception"),  # pure
    ("planning", "platform", "report"),  # pure; the Backend protocol; run directories judged anywhere
    ("ros2", "run_events", "safety"),  # ROS 2 transport; what the recorder publishes; below both users
    ("backends", "behaviours"),  # a behaviour sees the platform only, a backend never a behaviour
    ("live_view", "run_record", "trees", "vehicle_sim", "worldgen"),
    ("runner", "testing"),
    ("mission_run",),  # one run into its run directory: below both of its callers
    ("campaign",),
    ("cli",),
    ("__main__",),
)
"""Bottom first."""

# Fly any vehicle through the Backend protocol (flie_bt.platform), never through a concrete backend.
PROTOCOL_ONLY = ("behaviours", "trees", "live_view", "run_record", "runner", "mission_run")


def _package(path: Path) -> str:
    parts = path.relative_to(SOURCE).parts
    return parts[0] if len(parts) > 1 else parts[0].removesuffix(".py")


def _targets(node: ast.AST, path: Path) -> list[str]:
    """The flie_bt modules an import statement names, dotted below flie_bt (``backends.scripted``)."""
    if isinstance(node, ast.Import):
        return [a.name.removeprefix("flie_bt.") for a in node.names if a.name.startswith("flie_bt.")]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:  # relative: resolved against the importing module's package
        here = path.relative_to(SOURCE).parent.parts
        base = ".".join(here[: len(here) - node.level + 1])
        module = ".".join(p for p in (base, node.module or "") if p)
    elif node.module == "flie_bt" or (node.module or "").startswith("flie_bt."):
        module = node.module.removeprefix("flie_bt").removeprefix(".")
    else:
        return []
    if module:
        return [module]
    # ``from flie_bt import cli``: the named modules; a name that is no module is the root's own.
    return [
        a.name if (SOURCE / a.name).is_dir() or (SOURCE / f"{a.name}.py").is_file() else "__init__"
        for a in node.names
    ]


def package_imports() -> dict[tuple[str, str], list[str]]:
    """(importing package, imported package) -> where: ``file:line`` of each import across packages."""
    arrows: dict[tuple[str, str], list[str]] = collections.defaultdict(list)
    for path in sorted(SOURCE.rglob("*.py")):
        source = _package(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            for module in _targets(node, path):
                target = module.split(".")[0]
                if target != source:
                    arrows[source, target].append(f"{path.relative_to(SOURCE.parent)}:{node.lineno}")
    return arrows


ARROWS = package_imports()
LAYER = {package: n for n, layer in enumerate(LAYERS) for package in layer}


def test_every_package_has_one_place_in_the_order():
    packages = {_package(path) for path in SOURCE.rglob("*.py")}
    listed = [package for layer in LAYERS for package in layer]
    assert len(listed) == len(set(listed)), "a package is listed twice"
    assert packages == set(listed), "place each new package in LAYERS (and remove each removed one)"


def test_the_package_graph_has_no_cycle():
    graph: dict[str, set[str]] = collections.defaultdict(set)
    for source, target in ARROWS:
        graph[source].add(target)
    graphlib.TopologicalSorter(graph).static_order()  # raises CycleError, naming the cycle


def test_every_import_runs_down_the_layers():
    up = [
        f"{source} (layer {LAYER[source]}) -> {target} (layer {LAYER[target]}): {', '.join(where)}"
        for (source, target), where in sorted(ARROWS.items())
        if LAYER[target] >= LAYER[source]
    ]
    assert not up, "imports that do not run down:\n" + "\n".join(up)


@pytest.mark.parametrize("package", PROTOCOL_ONLY)
def test_no_concrete_backend_above_the_protocol(package):
    assert (package, "backends") not in ARROWS, ARROWS.get((package, "backends"))


def test_the_import_reader_sees_every_form_of_import():
    """The parser the order rests on: absolute, from-package, relative and lazy imports all count."""
    source = (
        "import flie_bt.backends.scripted\n"
        "from flie_bt import cli, __version__\n"
        "from .. import platform\n"
        "from .rules import X\n"
        "def f():\n"
        "    from flie_bt.trees.loader import Mission\n"
    )
    path = SOURCE / "safety" / "rules.py"  # named as if it were this file; only its place matters
    found = [t for node in ast.walk(ast.parse(source)) for t in _targets(node, path)]
    assert sorted(found) == sorted(
        ["backends.scripted", "cli", "__init__", "platform", "safety.rules", "trees.loader"]
    )
