"""The tree as the live view draws it, and which of its nodes fit in a given number of rows."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import py_trees
from py_trees.common import Status


@dataclass(frozen=True)
class Node:
    """One tree node as the live view draws it (a copy: the view never holds the tree between draws)."""

    depth: int
    kind: str  # "sequence_with_memory", ..., "behaviour": the keys of py_trees' display symbols
    name: str
    status: Status
    feedback: str
    parent: int  # index of the parent in the pre-order list, -1 for the root


Row = int | tuple[int, int]  # a node's index, or (depth, n): a line standing for n hidden nodes


def nodes_of(
    root: py_trees.behaviour.Behaviour, tip: py_trees.behaviour.Behaviour | None = None
) -> tuple[list[Node], int]:
    """The tree in pre-order (the order of py_trees' text display), and the index of ``tip`` in it (0
    when it is None or not in the tree)."""
    out: list[Node] = []
    found = 0

    def visit(node: py_trees.behaviour.Behaviour, depth: int, parent: int) -> None:
        nonlocal found
        index = len(out)
        if node is tip:
            found = index
        message = node.feedback_message.replace("\n", " ") if node.feedback_message else ""
        out.append(Node(depth, _kind(node), node.name.replace("\n", " "), node.status, message, parent))
        for child in node.children:
            visit(child, depth + 1, index)

    visit(root, 0, -1)
    return out, found


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    if isinstance(node, py_trees.composites.Parallel):
        return "parallel"
    if isinstance(node, py_trees.decorators.Decorator):
        return "decorator"
    if isinstance(node, py_trees.composites.Sequence):
        return "sequence_with_memory" if node.memory else "sequence_without_memory"
    if isinstance(node, py_trees.composites.Selector):
        return "selector_with_memory" if node.memory else "selector_without_memory"
    return "behaviour"


def layout(nodes: Sequence[Node], tip: int, height: int) -> list[Row]:
    """The rows to draw in ``height`` lines: every node when they fit, else fewer, the tip always kept.

    Nodes are hidden in batches, from the least to the most relevant to the tip (the running leaf):
    the children of composites off its path (one composite at a time, the deepest and farthest first),
    then siblings of its ancestors (shallowest first), then its own siblings (farthest first), then its
    ancestors (root first). A run of hidden
    nodes takes one ``… N more`` line; a run of one is drawn as the node itself (it costs the same).
    """
    if height <= 0 or not nodes:
        return []
    visible = [True] * len(nodes)
    rows = _rows(nodes, visible)
    for batch in _hiding_order(nodes, tip):
        if len(rows) <= height:
            return rows
        for index in batch:
            visible[index] = False
        rows = _rows(nodes, visible)
    if len(rows) <= height:
        return rows
    at = rows.index(tip)  # what is left: the tip between at most two elision lines
    start = max(0, min(at, len(rows) - height))
    return rows[start : start + height]


def _rows(nodes: Sequence[Node], visible: Sequence[bool]) -> list[Row]:
    rows: list[Row] = []
    run: list[int] = []

    def close_run() -> None:
        if len(run) == 1:
            rows.append(run[0])
        elif run:
            rows.append((min(nodes[i].depth for i in run), len(run)))
        run.clear()

    for index, shown in enumerate(visible):
        if shown:
            close_run()
            rows.append(index)
        else:
            run.append(index)
    close_run()
    return rows


def _hiding_order(nodes: Sequence[Node], tip: int) -> list[list[int]]:
    path: list[int] = []
    at = tip
    while at >= 0:
        path.append(at)
        at = nodes[at].parent
    on_path = set(path)
    tip_parent = nodes[tip].parent
    along = {i for i, n in enumerate(nodes) if n.parent in on_path}  # children of the path's nodes
    batches: list[list[int]] = []
    children: dict[int, list[int]] = {}
    for i, n in enumerate(nodes):
        children.setdefault(n.parent, []).append(i)

    def below(i: int) -> list[int]:
        return [d for c in children.get(i, []) for d in (c, *below(c))]

    # composites off the path fold up one at a time, the deepest first, then the farthest from the tip
    folds = [i for i in range(len(nodes)) if i not in on_path and i in children]
    for i in sorted(folds, key=lambda i: (-nodes[i].depth, -abs(i - tip))):
        batches.append(below(i))
    uncles = [i for i in along if i not in on_path and nodes[i].parent != tip_parent]
    for depth in sorted({nodes[i].depth for i in uncles}):
        batches.append([i for i in uncles if nodes[i].depth == depth])
    siblings = [i for i in along if i not in on_path and nodes[i].parent == tip_parent]
    batches.extend([i] for i in sorted(siblings, key=lambda i: -abs(i - tip)))
    batches.extend([i] for i in reversed(path[1:]))
    return batches
