"""A behaviour node: its parameters resolved through the layers above it and checked against the
behaviour's declaration, its blackboard remappings composed through subtrees, then the behaviour made.

A parameter comes from the node itself, else the innermost enclosing layer that sets it (subtree calls,
includes, the mission's ``parameters:``, the camera section), else the declared default.
"""

from __future__ import annotations

import contextlib
from typing import Any

import py_trees

from flie_bt.config.errors import suggest
from flie_bt.config.fields import key_mark, value_mark
from flie_bt.trees.registry import NodeType, is_required
from flie_bt.trees.scope import OverrideLayer, Scope, remap_layer, short_key
from flie_bt.trees.written import NodeErrors, WrittenNode


def behaviour_node(
    errors: NodeErrors,
    node_type: NodeType,
    node: WrittenNode,
    default_name: str | None,
    scope: Scope,
    below: tuple[OverrideLayer, ...],
) -> py_trees.behaviour.Behaviour | None:
    """Build one behaviour; None when it has errors. ``below``: the layers under every subtree call."""
    body, node_path, mark = node.body, node.path, node.mark
    declared = node_type.parameter_names
    reserved = ["name", "remap"] if node_type.remappable else ["name"]
    for key in body:
        if key not in declared and key not in reserved:
            errors.error(
                f"unknown parameter '{key}' of {node_type.name}",
                key_mark(body, key, body.mark),
                f"{node_path}.{key}",
                expected=("one of " + ", ".join(declared + reserved)),
                suggestion=suggest(str(key), declared + reserved),
            )
    name = errors.name(body, node_path, default_name or node_type.name.rpartition(":")[2])
    values: dict[str, Any] = {}
    ok = True
    layers = [*scope.params, *below]
    for layer in layers:
        layer.reached = True
        layer.declared.update(declared)
    for spec in node_type.parameters:
        source = None
        if spec.name in body:
            source = (body, f"{node_path}.{spec.name}", None)
        else:
            for layer in layers:
                if spec.name in layer.values:
                    source = (layer.values, f"{layer.path}.{spec.name}", layer.label)
                    break
        if source is None:
            if is_required(spec):
                if not scope.lenient:
                    errors.error(
                        f"missing required parameter '{spec.name}' of {node_type.name}",
                        mark,
                        node_path,
                        expected=f"{spec.name}: {getattr(spec, 'expected', 'a value')} on the node, in a "
                        "subtree call or in the mission's parameters",
                    )
                ok = False
            continue
        container, vpath, label = source
        value = container[spec.name]
        vmark = value_mark(container, spec.name, mark)
        converted, problem = _validate(spec, value)
        if problem is not None:
            ok = False
            if label and not errors.first_inherited(vmark, vpath):
                continue  # an inherited value: reported once, where it is written
            via = f" (inherited by {node_type.name} at {mark})" if label else ""
            errors.error(
                f"bad value for parameter '{spec.name}' of {node_type.name}: {problem}{via}",
                vmark,
                vpath,
                expected=getattr(spec, "expected", None),
            )
            continue
        values[spec.name] = converted
    remappings = _remappings(errors, node_type, node, scope)
    if remappings is None:
        ok = False
    if not ok:
        return None
    try:
        return node_type.factory(name=name, remappings=remappings or None, **values)
    except Exception as exc:
        errors.error(
            f"{node_type.name} could not be built: {type(exc).__name__}: {exc}",
            mark,
            node_path,
            expected=f"parameters that {node_type.name} accepts",
        )
        return None


def _remappings(
    errors: NodeErrors, node_type: NodeType, node: WrittenNode, scope: Scope
) -> dict[str, str] | None:
    """The node's own remaps composed with the enclosing subtrees' (inner first); None on error."""
    body, node_path, mark = node.body, node.path, node.mark
    own = remap_layer(errors, body, node_path, mark, node_type.name) if "remap" in body else None
    if "remap" in body and own is None:
        return None
    keys = node_type.keys
    if own is not None and keys is not None:
        bad = [k for k in own.values if k not in keys]
        for k in bad:
            short = [short_key(c) for c in keys]
            shown = short_key(k)
            errors.error(
                f"{node_type.name} has no blackboard key '{shown}'",
                key_mark(own.values, k, mark),
                f"{node_path}.remap.{shown}",
                expected="one of " + ", ".join(short),
                suggestion=suggest(shown, short),
            )
        if bad:
            return None
    layers = [*([own] if own else []), *scope.remaps]
    if not layers:
        return {}
    candidates = list(keys) if keys is not None else list(own.values if own else [])
    result: dict[str, str] = {}
    for key in candidates:
        target = key
        for layer in layers:
            layer.reached = True
            layer.declared.add(target)
            if target in layer.values:
                target = layer.values[target]
        if target != key:
            result[key] = target
    return result


def _validate(spec: Any, value: Any) -> tuple[Any, str | None]:
    """(converted, None) or (value, why) for a declared parameter (FLIE Parameter or schema Field)."""
    if getattr(spec, "type", None) is float and isinstance(value, str):
        with contextlib.suppress(ValueError):  # YAML 1.1 reads 1e-3 as a string
            value = float(value)
    try:
        return spec.validate(value), None
    except (ValueError, TypeError, ArithmeticError) as exc:  # float(10**400): OverflowError
        text = str(exc)
        marker = f"got {value!r}"
        why = text[text.index(marker) :] if marker in text else text
        return value, why
