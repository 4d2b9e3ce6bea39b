"""Mission-file nodes -> py_trees behaviours: the walk over the tree, checking everything on the way and
collecting the errors.

A node is written the way BehaviorTree.CPP users think of an XML element: its *type* is the one key of a
mapping, its attributes are the mapping under it::

    - Inspect: {d_safety: 1.0, remap: {cloud: /flie/other}}    # a behaviour with a parameter and a remap
    - Land                                                       # a behaviour with all defaults
    - sequence: {name: Mission, memory: true, children: [...]}  # a composite
    - timeout: {duration: 30.0, child: {GoTo: {key: /flie/explore/target}}}   # a decorator
    - FLIE: {d_safety: 1.2}                                      # a subtree, with a parameter override

The :class:`TreeBuilder` tells the kinds of node apart and builds each: composites and decorators from
their tables (flie_bt.trees.composites, flie_bt.trees.decorators), subtree calls by laying their
overrides over the subtree's body (flie_bt.trees.scope), behaviours with their parameters resolved and
checked (flie_bt.trees.behaviour_nodes). It records every problem as a
:class:`~flie_bt.config.errors.MissionError` and carries on, so one run reports a file's errors together.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import py_trees

from flie_bt.config.errors import Mark, MissionError, suggest
from flie_bt.config.fields import item_mark, key_mark, value_mark
from flie_bt.config.marked_yaml import MarkedDict
from flie_bt.trees.behaviour_nodes import behaviour_node
from flie_bt.trees.composites import COMPOSITES
from flie_bt.trees.decorator_args import DECORATOR_ARGS
from flie_bt.trees.decorators import DECORATORS, BackendTimeout
from flie_bt.trees.registry import Registry
from flie_bt.trees.scope import OverrideLayer, Scope, SubtreeDef, remap_layer, report_unused_keys
from flie_bt.trees.written import NodeErrors, WrittenNode

__all__ = ["BackendTimeout", "TreeBuilder"]  # BackendTimeout: its import path before the split

Behaviour = py_trees.behaviour.Behaviour


class TreeBuilder:
    """Builds py_trees nodes from mission-file nodes, collecting MissionErrors in ``errors``."""

    def __init__(
        self,
        registry: Registry,
        subtrees: Mapping[str, SubtreeDef],
        mission_parameters: OverrideLayer | None = None,
        fallback_parameters: OverrideLayer | None = None,
        errors: list[MissionError] | None = None,
    ) -> None:
        self.registry = registry
        self.subtrees = dict(subtrees)
        self.mission_parameters = mission_parameters
        self.fallback_parameters = fallback_parameters  # below the mission's: the camera's FOV
        self.log = NodeErrors(errors)
        self.errors: list[MissionError] = self.log.errors
        self.used_types: set[str] = set()

    def node_type_names(self) -> list[str]:
        """Every name a node may have: composites, decorators, subtrees, behaviours."""
        return [*COMPOSITES, *DECORATORS, "subtree", *self.subtrees, *self.registry.names()]

    def report_unused_keys(
        self, layer: OverrideLayer, where: str, remap: bool, fallback: set[str] | None = None
    ) -> None:
        """Report keys of an override layer that no behaviour under it declares (misspelt or useless)."""
        report_unused_keys(self.log, layer, where, remap, fallback)

    # -------------------------------------------------------------------------------------------- nodes
    def build(
        self, raw: Any, path: str, mark: Mark, scope: Scope, default_name: str | None = None
    ) -> Behaviour | None:
        """Build one node (and its children); None when it has errors (recorded in ``errors``)."""
        if isinstance(raw, str):
            type_name, body, body_mark = raw, None, mark
        elif isinstance(raw, dict) and len(raw) == 1:
            type_name = next(iter(raw))
            body = raw[type_name]
            body_mark = value_mark(raw, type_name, mark)
            mark = key_mark(raw, type_name, mark)
        elif isinstance(raw, dict) and raw:
            types = [k for k in raw if isinstance(k, str) and k in self.node_type_names()]
            hint = ""
            if len(types) == 1:
                others = ", ".join(str(k) for k in raw if k != types[0])
                hint = f" (indent {others} under '{types[0]}'?)"
            self.log.error(
                "a node is a mapping with exactly one key, its type; found keys "
                + ", ".join(repr(k) for k in raw)
                + hint,
                mark,
                path,
                expected="e.g. '- Inspect: {d_safety: 1.0}' or '- sequence: {children: [...]}'",
            )
            return None
        else:
            self.log.error(
                f"expected a node, got {raw!r}",
                mark,
                path,
                expected="a behaviour name, or a mapping with one key naming the node type",
            )
            return None
        if not isinstance(type_name, str):
            self.log.error(f"a node type must be a name, got {type_name!r}", mark, path, expected="a name")
            return None
        node_path = f"{path}.{type_name}" if path else type_name

        if type_name in COMPOSITES:
            return self._composite(type_name, body, node_path, mark, body_mark, scope, default_name)
        if type_name in DECORATORS:
            return self._decorator(type_name, body, node_path, mark, body_mark, scope, default_name)
        if type_name == "subtree":
            return self._subtree_call(None, body, node_path, mark, body_mark, scope, default_name)
        if type_name in self.subtrees:
            if type_name in self.registry:
                self.log.error(
                    f"'{type_name}' names both a subtree and a behaviour",
                    mark,
                    node_path,
                    expected="distinct names (use '- subtree: {id: ...}' to call the subtree)",
                )
                return None
            return self._subtree_call(type_name, body, node_path, mark, body_mark, scope, default_name)
        try:
            node_type = self.registry.get(type_name)
        except KeyError:
            self.log.error(
                f"unknown node type '{type_name}'",
                mark,
                node_path,
                expected="a behaviour, composite, decorator or subtree name (or package.module:Class)",
                suggestion=suggest(type_name, self.node_type_names()),
            )
            return None
        except (Exception, SystemExit) as exc:  # a module:Class that does not import (or exits)
            self.log.error(
                f"cannot load behaviour '{type_name}': {type(exc).__name__}: {exc}",
                mark,
                node_path,
                expected="an importable package.module:Class, a py_trees.behaviour.Behaviour subclass",
            )
            return None
        attributes = self.log.attributes(body, node_path, body_mark, node_type.name)
        if attributes is None:
            return None
        self.used_types.add(node_type.name)
        below = tuple(layer for layer in (self.mission_parameters, self.fallback_parameters) if layer)
        node = WrittenNode(type_name, attributes, node_path, mark)
        return behaviour_node(self.log, node_type, node, default_name, scope, below)

    def _children(self, body: MarkedDict, node_path: str, mark: Mark, scope: Scope) -> list[Behaviour] | None:
        if "children" not in body:
            self.log.error("missing 'children'", mark, node_path, expected="children: [node, ...]")
            return None
        raw = body["children"]
        cmark = value_mark(body, "children", mark)
        if not isinstance(raw, list) or not raw:
            self.log.error(
                f"'children' must be a non-empty list of nodes, got {raw!r}",
                cmark,
                f"{node_path}.children",
                "a list of nodes",
            )
            return None
        built = [
            self.build(child, f"{node_path}.children[{i}]", item_mark(raw, i, cmark), scope)
            for i, child in enumerate(raw)
        ]
        if any(c is None for c in built):
            return None
        return built  # type: ignore[return-value]

    def _composite(
        self,
        type_name: str,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> Behaviour | None:
        composite = COMPOSITES[type_name]
        if isinstance(body, list):  # shorthand: `- sequence: [a, b, c]`
            wrapped = MarkedDict(children=body)
            wrapped.mark = body_mark
            wrapped.key_marks = {"children": body_mark}
            wrapped.value_marks = {"children": body_mark}
            body = wrapped
        body = self.log.attributes(body, node_path, body_mark, f"a {type_name}")
        if body is None:
            return None
        allowed = ["name", *composite.keys, "children"]
        self.log.unknown_keys(body, allowed, node_path, f"a {type_name}")
        name = self.log.name(body, node_path, default_name or composite.default_name)
        children = self._children(body, node_path, mark, scope)
        return composite.make(self.log, WrittenNode(type_name, body, node_path, mark), name, children)

    def _decorator(
        self,
        type_name: str,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> Behaviour | None:
        spec = DECORATORS[type_name]
        body = self.log.attributes(body, node_path, body_mark, f"a {type_name} decorator")
        if body is None:
            return None
        allowed = ["name", "child", *spec.keys]
        self.log.unknown_keys(body, allowed, node_path, f"a {type_name} decorator")
        default = default_name or "".join(w.capitalize() for w in type_name.split("_"))
        name = self.log.name(body, node_path, default)
        node = WrittenNode(type_name, body, node_path, mark)
        kwargs: dict[str, Any] = {}
        ok = True
        for key in spec.keys:
            value, good = DECORATOR_ARGS[key](self.log, node)
            ok = ok and good
            kwargs.update(value)
        if "child" not in body:
            self.log.error(f"missing 'child' of {type_name}", mark, node_path, expected="child: <node>")
            return None
        child = self.build(body["child"], f"{node_path}.child", value_mark(body, "child", mark), scope)
        if child is None or not ok:
            return None
        return spec.cls(name=name, child=child, **kwargs)

    def _subtree_call(
        self,
        subtree_id: str | None,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> Behaviour | None:
        if subtree_id is None and isinstance(body, str):  # `- subtree: FLIE`
            subtree_id, body = body, None
        body = self.log.attributes(body, node_path, body_mark, "a subtree call")
        if body is None:
            return None
        if subtree_id is None:
            subtree_id = body.get("id")
            if not isinstance(subtree_id, str):
                self.log.error(
                    "a subtree call needs 'id', the subtree's name",
                    mark,
                    f"{node_path}.id",
                    "id: <subtree name>",
                    None,
                )
                return None
        if subtree_id not in self.subtrees:  # `- subtree: Name` and `- subtree: {id: Name}` alike
            self.log.error(
                f"unknown subtree '{subtree_id}'",
                value_mark(body, "id", body_mark) if "id" in body else body_mark,
                f"{node_path}.id",
                expected="a subtree defined in 'subtrees:' or an included file",
                suggestion=suggest(subtree_id, self.subtrees),
            )
            return None
        definition = self.subtrees[subtree_id]
        if subtree_id in scope.stack:
            chain = " -> ".join([*scope.stack[scope.stack.index(subtree_id) :], subtree_id])
            self.log.error(
                f"subtree recursion: {chain}", mark, node_path, expected="a subtree that does not call itself"
            )
            return None
        definition.used = True
        overrides = MarkedDict({k: v for k, v in body.items() if k not in ("id", "name", "remap")})
        overrides.mark = body.mark
        overrides.key_marks = {k: m for k, m in body.key_marks.items() if k in overrides}
        overrides.value_marks = {k: m for k, m in body.value_marks.items() if k in overrides}
        label = f"subtree {subtree_id} called at {mark}"
        params_layer = OverrideLayer(overrides, node_path, label)
        remaps_layer = remap_layer(self.log, body, node_path, mark, label)
        new_scope = Scope(
            params=(params_layer, *scope.params, *[p for p in definition.params if p not in scope.params]),
            remaps=(
                *([remaps_layer] if remaps_layer else []),
                *scope.remaps,
                *[r for r in definition.remaps if r not in scope.remaps],
            ),
            stack=(*scope.stack, subtree_id),
            lenient=scope.lenient,
        )
        name = self.log.name(body, node_path, default_name or subtree_id)
        root = self.build(definition.body, definition.path, definition.mark, new_scope, default_name=name)
        self.report_unused_keys(params_layer, f"subtree {subtree_id}", remap=False)
        if remaps_layer:
            self.report_unused_keys(remaps_layer, f"subtree {subtree_id}", remap=True)
        if root is not None and "name" in body:
            root.name = name
        return root
