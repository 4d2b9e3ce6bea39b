"""The arguments decorators take, one table entry each: how an argument is read and checked and which
py_trees keyword it becomes.

Most are one field (flie_bt.config.fields) with a message and a conversion (:class:`FieldArg`); the
one_shot policy and the eternal_guard condition are read by their own functions.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from py_trees.common import OneShotPolicy, Status

from flie_bt.config.errors import suggest
from flie_bt.config.fields import Field, check_value, value_mark
from flie_bt.config.marked_yaml import MarkedDict
from flie_bt.trees.registry import OPERATORS, STATUS_NAMES
from flie_bt.trees.written import NodeErrors, WrittenNode, loose_spelling

# (errors, the decorator as written) -> (py_trees keyword arguments, whether the argument is good)
ReadArg = Callable[[NodeErrors, WrittenNode], tuple[dict[str, Any], bool]]

ONESHOT_POLICIES = ("on_completion", "on_successful_completion")


@dataclass(frozen=True)
class FieldArg:
    """One decorator argument: its field (type, default; flie_bt.config.fields), what the message says
    a valid value is, the py_trees keyword, a test a range cannot say, and the conversion to py_trees'."""

    field: Field
    expected: str
    keyword: str
    accept: Callable[[Any], bool] = lambda value: True
    convert: Callable[[Any], Any] = lambda value: value
    missing: str = ""  # the expected text when a required argument is absent

    def __call__(self, errors: NodeErrors, node: WrittenNode) -> tuple[dict[str, Any], bool]:
        """Read the argument from the decorator's attributes."""
        key, body = self.field.name, node.body
        if key not in body and self.field.required:
            errors.error(f"missing '{key}' of {node.type_name}", node.mark, node.path, self.missing)
            return {}, False
        given = body.get(key, self.field.default)
        converted, problem = check_value(given, self.field)
        if problem is not None or not self.accept(converted):
            errors.error(
                f"bad {key} {given!r}", value_mark(body, key, node.mark), f"{node.path}.{key}", self.expected
            )
            return {}, False
        return {self.keyword: self.convert(converted)}, True


def one_shot_policy(errors: NodeErrors, node: WrittenNode) -> tuple[dict[str, Any], bool]:
    """``policy:`` of one_shot, spelt with or without underscores."""
    value = node.body.get("policy", "on_completion")
    name = {loose_spelling(p): p for p in ONESHOT_POLICIES}.get(loose_spelling(str(value)))
    if name is None:
        errors.error(
            f"unknown one_shot policy {value!r}",
            value_mark(node.body, "policy", node.mark),
            f"{node.path}.policy",
            "one of " + ", ".join(ONESHOT_POLICIES),
            suggest(str(value), ONESHOT_POLICIES),
        )
        return {}, False
    return {"policy": OneShotPolicy[name.upper()]}, True


def guard_condition(errors: NodeErrors, node: WrittenNode) -> tuple[dict[str, Any], bool]:
    """``condition:`` of eternal_guard: a blackboard comparison or an importable package.module:function."""
    body, node_path, mark = node.body, node.path, node.mark
    kpath = f"{node_path}.condition"
    if "condition" not in body:
        errors.error(
            "missing 'condition' of eternal_guard",
            mark,
            node_path,
            "condition: {variable: /flie/key, operator: '==', value: ...} or package.module:function",
        )
        return {}, False
    cond = body["condition"]
    cmark = value_mark(body, "condition", mark)
    if isinstance(cond, str):
        module_name, _, attr = cond.partition(":")
        try:
            fn = getattr(importlib.import_module(module_name), attr)
            if not callable(fn):
                raise TypeError("not callable")
        except (Exception, SystemExit) as exc:
            errors.error(
                f"cannot load condition {cond!r}: {exc}",
                cmark,
                kpath,
                "an importable package.module:function",
            )
            return {}, False
        return {"condition": fn}, True
    if not isinstance(cond, MarkedDict):
        errors.error(f"bad condition {cond!r}", cmark, kpath, "a mapping {variable, operator, value}")
        return {}, False
    errors.unknown_keys(cond, ["variable", "operator", "value"], kpath, "a guard condition")
    variable = cond.get("variable")
    op = cond.get("operator", "==")
    ok = True
    if not isinstance(variable, str) or not variable:
        errors.error(
            "the condition needs a 'variable'", cmark, f"{kpath}.variable", "a blackboard variable name"
        )
        ok = False
    if not isinstance(op, str) or op not in OPERATORS:
        errors.error(
            f"unknown operator {op!r}",
            value_mark(cond, "operator", cmark),
            f"{kpath}.operator",
            "one of " + ", ".join(OPERATORS),
        )
        ok = False
    if "value" not in cond:
        errors.error("the condition needs a 'value'", cmark, f"{kpath}.value", "the value to compare with")
        ok = False
    if not ok:
        return {}, False
    compare = OPERATORS[op]
    value = cond["value"]
    key = str(variable).split(".")[0]

    def condition(blackboard: Any) -> bool:
        try:
            return bool(compare(blackboard.get(variable), value))
        except (KeyError, AttributeError):
            return False  # not written yet: the guard does not hold

    return {"condition": condition, "blackboard_keys": [key]}, True


DECORATOR_ARGS: dict[str, ReadArg] = {
    "num_success": FieldArg(
        Field("num_success", int, -1),
        "an integer >= 1, or -1 for forever",
        "num_success",
        lambda n: n >= 1 or n == -1,
    ),
    "num_failures": FieldArg(Field("num_failures", int, 3, minimum=1), "an integer >= 1", "num_failures"),
    "duration": FieldArg(
        Field("duration", float, unit="s", numeric_strings=False),
        "a finite number > 0 s",
        "duration",
        lambda seconds: seconds > 0,
        missing="duration: seconds (backend clock)",
    ),
    "status": FieldArg(
        Field("status", str, "SUCCESS"),
        "one of " + ", ".join(STATUS_NAMES),
        "status",
        lambda name: name.upper() in STATUS_NAMES,
        lambda name: Status[name.upper()],
    ),
    "variable": FieldArg(
        Field("variable", str, None), "a blackboard variable name", "variable_name", lambda name: bool(name)
    ),
    "policy": one_shot_policy,
    "condition": guard_condition,
}
