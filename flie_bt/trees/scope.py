"""What applies where a node is built: the parameter and remap layers laid over it (subtree calls,
includes, the mission), the subtree call stack, and the subtree definitions those calls name.

A layer remembers which names the behaviours under it declared, so that a key nothing declares (a
misspelling, or an override with no effect) is reported where it is written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from flie_bt.config.errors import Mark, suggest
from flie_bt.config.fields import key_mark, value_mark
from flie_bt.config.marked_yaml import MarkedDict
from flie_bt.trees.written import NodeErrors

NAMESPACE = "/flie"


def absolute_key(name: str) -> str:
    """``cloud`` -> ``/flie/cloud``; absolute keys unchanged (the FLIE behaviours' short form)."""
    return name if name.startswith("/") else f"{NAMESPACE}/{name}"


def short_key(name: str) -> str:
    """``/flie/cloud`` -> ``cloud``, as the file may write it; other keys unchanged."""
    return name[len(NAMESPACE) + 1 :] if name.startswith(NAMESPACE + "/") else name


@dataclass(eq=False)
class OverrideLayer:
    """A parameters/remap mapping that applies to many behaviours (subtree call, include, mission).

    ``declared`` collects the parameter names (or keys) of the behaviours it covered, to tell an unused
    override from a misspelt one.
    """

    values: MarkedDict
    path: str
    label: str
    declared: set[str] = field(default_factory=set)
    reached: bool = False


@dataclass(eq=False)
class SubtreeDef:
    """A named subtree as written: its root node (unbuilt), where it is, and include-level layers."""

    name: str
    body: Any
    mark: Mark
    path: str
    doc: str = ""
    params: tuple[OverrideLayer, ...] = ()  # include-level parameter overrides
    remaps: tuple[OverrideLayer, ...] = ()  # include-level remaps
    library: bool = False
    used: bool = False
    defined_at: Mark | None = None  # where the name is written


@dataclass(frozen=True)
class Scope:
    """Where a node is being built: the enclosing overrides (innermost first) and subtree call stack."""

    params: tuple[OverrideLayer, ...] = ()
    remaps: tuple[OverrideLayer, ...] = ()
    stack: tuple[str, ...] = ()
    lenient: bool = False  # checking an unused subtree: required parameters may come from a caller


def remap_layer(
    errors: NodeErrors, body: MarkedDict, node_path: str, mark: Mark, label: str
) -> OverrideLayer | None:
    """The node's ``remap:`` as a layer of absolute keys; None when absent or not a mapping."""
    if "remap" not in body:
        return None
    raw = body["remap"]
    rmark = value_mark(body, "remap", mark)
    if not isinstance(raw, MarkedDict):
        errors.error(
            f"'remap' must be a mapping, got {raw!r}", rmark, f"{node_path}.remap", "{key: other_key}"
        )
        return None
    clean = MarkedDict()
    clean.mark = raw.mark
    for k, v in raw.items():
        if not isinstance(k, str) or not isinstance(v, str) or not v:
            errors.error(
                f"bad remapping {k!r}: {v!r}",
                key_mark(raw, k, rmark),
                f"{node_path}.remap.{k}",
                "key names as strings, e.g. cloud: /uav2/cloud",
            )
            continue
        ak = absolute_key(k)
        clean[ak] = absolute_key(v)
        clean.key_marks[ak] = key_mark(raw, k, rmark)
        clean.value_marks[ak] = value_mark(raw, k, rmark)
    return OverrideLayer(clean, f"{node_path}.remap", label)


def report_unused_keys(
    errors: NodeErrors, layer: OverrideLayer, where: str, remap: bool, fallback: set[str] | None = None
) -> None:
    """Report keys of an override layer that no behaviour under it declares (misspelt or useless)."""
    if not layer.reached and fallback is None:
        return
    pool = layer.declared if layer.reached else (fallback or set())
    for key in layer.values:
        if key in pool:
            continue
        kind = "blackboard key" if remap else "parameter"
        shown = key
        candidates = pool
        if remap:
            shown = short_key(key)
            candidates = {short_key(c) for c in pool}
        errors.error(
            f"no behaviour in {where} declares the {kind} '{shown}'",
            key_mark(layer.values, key, layer.values.mark),
            f"{layer.path}.{shown}",
            expected=f"a {kind} of a behaviour in {where}",
            suggestion=suggest(str(shown), candidates),
        )
