"""The composites a mission file offers: one table entry each, naming the attributes it takes and the
function that makes the py_trees composite once its children are built.

A new composite is one entry in :data:`COMPOSITES`; the builder checks ``name`` and ``children`` and
reports unknown keys for every entry alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import py_trees
from py_trees.common import ParallelPolicy

from flie_bt.config.errors import suggest
from flie_bt.config.fields import item_mark, key_mark, value_mark
from flie_bt.trees.written import NodeErrors, WrittenNode, loose_spelling

Behaviour = py_trees.behaviour.Behaviour
# (errors, the node as written, its name, its children or None when a child has errors) -> the node
MakeComposite = Callable[[NodeErrors, WrittenNode, str, "list[Behaviour] | None"], "Behaviour | None"]

PARALLEL_POLICIES = ("success_on_all", "success_on_one", "success_on_selected")


@dataclass(frozen=True)
class Composite:
    """A composite the format offers: the name a node gets by default, the keys it takes besides
    ``name`` and ``children``, and what makes it."""

    default_name: str
    keys: tuple[str, ...]
    make: MakeComposite
    doc: str = ""


def with_memory(cls: type[py_trees.composites.Composite], memory_default: bool) -> MakeComposite:
    """A sequence or selector with ``memory:`` (true: resume at the running child; false: start over
    from the first child every tick)."""

    def make(
        errors: NodeErrors, node: WrittenNode, name: str, children: list[Behaviour] | None
    ) -> Behaviour | None:
        memory = errors.flag(node.body, "memory", node.path, memory_default)
        if children is None:
            return None
        return cls(name=name, memory=memory, children=children)

    return make


def parallel(
    errors: NodeErrors, node: WrittenNode, name: str, children: list[Behaviour] | None
) -> Behaviour | None:
    """py_trees' Parallel with its ``policy`` (and ``synchronise``, ``selected``) checked."""
    body, node_path, mark = node.body, node.path, node.mark
    policy_raw = body.get("policy", "success_on_all")
    pmark = value_mark(body, "policy", mark)
    policy_name = None
    if isinstance(policy_raw, str):
        policy_name = {loose_spelling(p): p for p in PARALLEL_POLICIES}.get(loose_spelling(policy_raw))
    if policy_name is None:
        errors.error(
            f"unknown parallel policy {policy_raw!r}",
            pmark,
            f"{node_path}.policy",
            expected="one of " + ", ".join(PARALLEL_POLICIES),
            suggestion=suggest(str(policy_raw), PARALLEL_POLICIES),
        )
        return None
    synchronise = errors.flag(body, "synchronise", node_path, True)
    if policy_name == "success_on_one" and "synchronise" in body:
        errors.error(
            "success_on_one has no 'synchronise' option",
            key_mark(body, "synchronise", mark),
            f"{node_path}.synchronise",
            expected="synchronise only with success_on_all or success_on_selected",
        )
    if children is None:
        return None
    if policy_name == "success_on_all":
        policy: ParallelPolicy.Base = ParallelPolicy.SuccessOnAll(synchronise=synchronise)
    elif policy_name == "success_on_one":
        policy = ParallelPolicy.SuccessOnOne()
    else:
        picked = _selected(errors, node, children)
        if picked is None:
            return None
        policy = ParallelPolicy.SuccessOnSelected(children=picked, synchronise=synchronise)
    if "selected" in body and policy_name != "success_on_selected":
        errors.error(
            "'selected' only applies to policy success_on_selected",
            key_mark(body, "selected", mark),
            f"{node_path}.selected",
            expected="policy: success_on_selected",
        )
        return None
    return py_trees.composites.Parallel(name=name, policy=policy, children=children)


def _selected(errors: NodeErrors, node: WrittenNode, children: list[Behaviour]) -> list[Behaviour] | None:
    """The children ``selected:`` names (success_on_selected); None when the list is bad."""
    selected_raw = node.body.get("selected")
    smark = value_mark(node.body, "selected", node.mark)
    if not isinstance(selected_raw, list) or not selected_raw:
        errors.error(
            "success_on_selected needs 'selected': the names of the children that must succeed",
            smark,
            f"{node.path}.selected",
            expected="a non-empty list of child names",
        )
        return None
    by_name = {c.name: c for c in children}
    picked = []
    for i, sel in enumerate(selected_raw):
        if not isinstance(sel, str) or sel not in by_name:
            errors.error(
                f"no child named {sel!r}",
                item_mark(selected_raw, i, smark),
                f"{node.path}.selected[{i}]",
                expected="one of " + ", ".join(repr(n) for n in by_name),
                suggestion=suggest(str(sel), by_name),
            )
        else:
            picked.append(by_name[sel])
    return picked if len(picked) == len(selected_raw) else None


_Seq, _Sel = py_trees.composites.Sequence, py_trees.composites.Selector
# memory defaults: a sequence resumes at its running child (BehaviorTree.CPP's Sequence); a selector
# re-checks higher priorities every tick (py_trees' classic priority selector, BT.CPP's ReactiveFallback).
COMPOSITES: dict[str, Composite] = {
    "sequence": Composite("Sequence", ("memory",), with_memory(_Seq, True), "children in turn"),
    "selector": Composite("Selector", ("memory",), with_memory(_Sel, False), "the first child that succeeds"),
    "parallel": Composite("Parallel", ("policy", "synchronise", "selected"), parallel, "children together"),
    "fallback": Composite("Selector", ("memory",), with_memory(_Sel, False), "BT.CPP's name for selector"),
    "reactive_sequence": Composite("Sequence", ("memory",), with_memory(_Seq, False), "memory false"),
    "reactive_selector": Composite("Selector", ("memory",), with_memory(_Sel, False), "memory false"),
}
