"""Mission-file nodes -> py_trees behaviours, checking everything on the way and collecting the errors.

A node is written the way BehaviorTree.CPP users think of an XML element: its *type* is the one key of a
mapping, its attributes are the mapping under it::

    - Inspect: {d_safety: 1.0, remap: {cloud: /flie/other}}    # a behaviour with a parameter and a remap
    - Land                                                       # a behaviour with all defaults
    - sequence: {name: Mission, memory: true, children: [...]}  # a composite
    - timeout: {duration: 30.0, child: {GoTo: {key: /flie/explore/target}}}   # a decorator
    - FLIE: {d_safety: 1.2}                                      # a subtree, with a parameter override

The :class:`TreeBuilder` walks such nodes, resolves each behaviour parameter (the node's own value, the
innermost enclosing subtree override, outer overrides, include-level overrides, the mission-wide
``parameters:``, the declared default), validates it against the behaviour's declaration, composes
blackboard remappings through subtrees, and builds the py_trees node. It records every problem as a
:class:`~flie_bt.config.errors.MissionError` and carries on, so one run reports a file's errors together.
"""

from __future__ import annotations

import contextlib
import importlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import OneShotPolicy, ParallelPolicy, Status

from flie_bt.config.errors import Mark, MissionError, suggest
from flie_bt.config.fields import Field, check_value
from flie_bt.config.marked_yaml import MarkedDict
from flie_bt.trees.registry import OPERATORS, STATUS_NAMES, NodeType, Registry, is_required

NAMESPACE = "/flie"

COMPOSITES = ("sequence", "selector", "parallel")
COMPOSITE_ALIASES = {"fallback": "selector", "reactive_sequence": "sequence", "reactive_selector": "selector"}
# memory defaults: a sequence resumes at its running child (BehaviorTree.CPP's Sequence); a selector
# re-checks higher priorities every tick (py_trees' classic priority selector, BT.CPP's ReactiveFallback).
MEMORY_DEFAULT = {"sequence": True, "selector": False}
PARALLEL_POLICIES = ("success_on_all", "success_on_one", "success_on_selected")
ONESHOT_POLICIES = ("on_completion", "on_successful_completion")


@dataclass(frozen=True)
class DecoratorArg:
    """One decorator argument: its field (type, default; flie_bt.config.fields), what the message says
    a valid value is, the py_trees keyword, a test a range cannot say, and the conversion to py_trees'."""

    field: Field
    expected: str
    keyword: str
    accept: Callable[[Any], bool] = lambda value: True
    convert: Callable[[Any], Any] = lambda value: value
    missing: str = ""  # the expected text when a required argument is absent


DECORATOR_ARGS: dict[str, DecoratorArg] = {
    "num_success": DecoratorArg(
        Field("num_success", int, -1),
        "an integer >= 1, or -1 for forever",
        "num_success",
        lambda n: n >= 1 or n == -1,
    ),
    "num_failures": DecoratorArg(Field("num_failures", int, 3, minimum=1), "an integer >= 1", "num_failures"),
    "duration": DecoratorArg(
        Field("duration", float, unit="s", numeric_strings=False),
        "a finite number > 0 s",
        "duration",
        lambda seconds: seconds > 0,
        missing="duration: seconds (backend clock)",
    ),
    "status": DecoratorArg(
        Field("status", str, "SUCCESS"),
        "one of " + ", ".join(STATUS_NAMES),
        "status",
        lambda name: name.upper() in STATUS_NAMES,
        lambda name: Status[name.upper()],
    ),
    "variable": DecoratorArg(
        Field("variable", str, None), "a blackboard variable name", "variable_name", lambda name: bool(name)
    ),
}


@dataclass(frozen=True)
class DecoratorSpec:
    """A decorator the format offers: its py_trees class and the keys it takes besides name/child."""

    cls: Callable[..., py_trees.behaviour.Behaviour]
    keys: tuple[str, ...] = ()
    doc: str = ""


class BackendTimeout(py_trees.decorators.Timeout):
    """py_trees' Timeout, timed on the backend's clock when setup() receives one.

    py_trees times out on the wall clock; a simulation that runs faster or slower than real time would
    then time out at the wrong moment. With ``setup(backend=...)`` the duration is backend seconds.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration: float = 5.0) -> None:
        super().__init__(name=name, child=child, duration=duration)
        self.clock: Callable[[], float] = time.monotonic

    def setup(self, **kwargs: Any) -> None:
        """Use ``backend.time`` as the clock when a backend is given."""
        backend = kwargs.get("backend")
        if backend is not None and hasattr(backend, "time"):
            self.clock = backend.time

    def initialise(self) -> None:
        """Start the countdown."""
        self.finish_time = self.clock() + self.duration
        self.feedback_message = ""

    def update(self) -> Status:
        """FAILURE (child invalidated) once the duration has passed while the child is still RUNNING."""
        now = self.clock()
        if self.decorated.status == Status.RUNNING and now > self.finish_time:
            self.feedback_message = "timed out"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = f"time still ticking ... [remaining: {self.finish_time - now:.2f}s]"
        else:
            self.feedback_message = "child finished before timeout triggered"
        return self.decorated.status


_D = py_trees.decorators
DECORATORS: dict[str, DecoratorSpec] = {
    "repeat": DecoratorSpec(_D.Repeat, ("num_success",), "repeat until num_success successes (-1: forever)"),
    "retry": DecoratorSpec(_D.Retry, ("num_failures",), "retry up to num_failures failures"),
    "timeout": DecoratorSpec(BackendTimeout, ("duration",), "FAILURE if still RUNNING after duration s"),
    "one_shot": DecoratorSpec(_D.OneShot, ("policy",), "run to completion once, then keep that status"),
    "eternal_guard": DecoratorSpec(_D.EternalGuard, ("condition",), "re-check a condition every tick"),
    "inverter": DecoratorSpec(_D.Inverter, (), "swap SUCCESS and FAILURE"),
    "success_is_failure": DecoratorSpec(_D.SuccessIsFailure),
    "success_is_running": DecoratorSpec(_D.SuccessIsRunning),
    "failure_is_success": DecoratorSpec(_D.FailureIsSuccess),
    "failure_is_running": DecoratorSpec(_D.FailureIsRunning),
    "running_is_failure": DecoratorSpec(_D.RunningIsFailure),
    "running_is_success": DecoratorSpec(_D.RunningIsSuccess),
    "pass_through": DecoratorSpec(_D.PassThrough),
    "count": DecoratorSpec(_D.Count, (), "count ticks and statuses of the child"),
    "status_to_blackboard": DecoratorSpec(_D.StatusToBlackboard, ("variable",), "write the child's status"),
    "condition": DecoratorSpec(_D.Condition, ("status",), "RUNNING until the child returns status"),
}


def absolute_key(name: str) -> str:
    """``cloud`` -> ``/flie/cloud``; absolute keys unchanged (the FLIE behaviours' short form)."""
    return name if name.startswith("/") else f"{NAMESPACE}/{name}"


@dataclass(eq=False)
class Layer:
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
    params: tuple[Layer, ...] = ()  # include-level parameter overrides
    remaps: tuple[Layer, ...] = ()  # include-level remaps
    library: bool = False
    used: bool = False
    defined_at: Mark | None = None  # where the name is written


@dataclass(frozen=True)
class Scope:
    """Where a node is being built: the enclosing overrides (innermost first) and subtree call stack."""

    params: tuple[Layer, ...] = ()
    remaps: tuple[Layer, ...] = ()
    stack: tuple[str, ...] = ()
    lenient: bool = False  # checking an unused subtree: required parameters may come from a caller


def _key_mark(d: Any, key: Any, fallback: Mark) -> Mark:
    return getattr(d, "key_marks", {}).get(key, getattr(d, "mark", fallback))


def _value_mark(d: Any, key: Any, fallback: Mark) -> Mark:
    return getattr(d, "value_marks", {}).get(key, getattr(d, "mark", fallback))


def _item_mark(seq: Any, i: int, fallback: Mark) -> Mark:
    marks = getattr(seq, "item_marks", [])
    return marks[i] if i < len(marks) else getattr(seq, "mark", fallback)


def _norm(word: str) -> str:
    return word.replace("_", "").replace("-", "").lower()


class TreeBuilder:
    """Builds py_trees nodes from mission-file nodes, collecting MissionErrors in ``errors``."""

    def __init__(
        self,
        registry: Registry,
        subtrees: Mapping[str, SubtreeDef],
        mission_parameters: Layer | None = None,
        fallback_parameters: Layer | None = None,
        errors: list[MissionError] | None = None,
    ) -> None:
        self.registry = registry
        self.subtrees = dict(subtrees)
        self.mission_parameters = mission_parameters
        self.fallback_parameters = fallback_parameters  # below the mission's: the camera's FOV
        self.errors: list[MissionError] = errors if errors is not None else []
        self._seen: set[str] = set()
        self._inherited_errors: set[tuple[Mark, str]] = set()
        self.used_types: set[str] = set()

    # ------------------------------------------------------------------------------------------ errors
    def error(
        self,
        message: str,
        mark: Mark,
        path: str,
        expected: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        """Record one error (the same error reached twice, e.g. through two subtree calls, counts once)."""
        err = MissionError(message, mark, path, expected, suggestion)
        text = err.format()
        if text not in self._seen:
            self._seen.add(text)
            self.errors.append(err)

    def _unknown_keys(
        self, body: MarkedDict, allowed: list[str], path: str, what: str, extra_hint: list[str] | None = None
    ) -> None:
        for key in body:
            if key not in allowed:
                pool = allowed + (extra_hint or [])
                self.error(
                    f"unknown key '{key}' in {what}",
                    _key_mark(body, key, body.mark),
                    f"{path}.{key}",
                    expected="one of " + ", ".join(allowed) if allowed else "no keys",
                    suggestion=suggest(str(key), pool),
                )

    def node_type_names(self) -> list[str]:
        """Every name a node may have: composites, decorators, subtrees, behaviours."""
        return [
            *COMPOSITES,
            *COMPOSITE_ALIASES,
            *DECORATORS,
            "subtree",
            *self.subtrees,
            *self.registry.names(),
        ]

    # -------------------------------------------------------------------------------------------- nodes
    def build(
        self, raw: Any, path: str, mark: Mark, scope: Scope, default_name: str | None = None
    ) -> py_trees.behaviour.Behaviour | None:
        """Build one node (and its children); None when it has errors (recorded in ``errors``)."""
        if isinstance(raw, str):
            type_name, body, body_mark = raw, None, mark
        elif isinstance(raw, dict) and len(raw) == 1:
            type_name = next(iter(raw))
            body = raw[type_name]
            body_mark = _value_mark(raw, type_name, mark)
            mark = _key_mark(raw, type_name, mark)
        elif isinstance(raw, dict) and raw:
            types = [k for k in raw if isinstance(k, str) and k in self.node_type_names()]
            hint = ""
            if len(types) == 1:
                others = ", ".join(str(k) for k in raw if k != types[0])
                hint = f" (indent {others} under '{types[0]}'?)"
            self.error(
                "a node is a mapping with exactly one key, its type; found keys "
                + ", ".join(repr(k) for k in raw)
                + hint,
                mark,
                path,
                expected="e.g. '- Inspect: {d_safety: 1.0}' or '- sequence: {children: [...]}'",
            )
            return None
        else:
            self.error(
                f"expected a node, got {raw!r}",
                mark,
                path,
                expected="a behaviour name, or a mapping with one key naming the node type",
            )
            return None
        if not isinstance(type_name, str):
            self.error(f"a node type must be a name, got {type_name!r}", mark, path, expected="a name")
            return None
        node_path = f"{path}.{type_name}" if path else type_name

        kind = COMPOSITE_ALIASES.get(type_name, type_name)
        if kind in COMPOSITES:
            return self._composite(type_name, kind, body, node_path, mark, body_mark, scope, default_name)
        if type_name in DECORATORS:
            return self._decorator(type_name, body, node_path, mark, body_mark, scope, default_name)
        if type_name == "subtree":
            return self._subtree_call(None, body, node_path, mark, body_mark, scope, default_name)
        if type_name in self.subtrees:
            if type_name in self.registry:
                self.error(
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
            self.error(
                f"unknown node type '{type_name}'",
                mark,
                node_path,
                expected="a behaviour, composite, decorator or subtree name (or package.module:Class)",
                suggestion=suggest(type_name, self.node_type_names()),
            )
            return None
        except (Exception, SystemExit) as exc:  # a module:Class that does not import (or exits)
            self.error(
                f"cannot load behaviour '{type_name}': {type(exc).__name__}: {exc}",
                mark,
                node_path,
                expected="an importable package.module:Class, a py_trees.behaviour.Behaviour subclass",
            )
            return None
        return self._behaviour(node_type, body, node_path, mark, body_mark, scope, default_name)

    def _body(self, body: Any, node_path: str, body_mark: Mark, what: str) -> MarkedDict | None:
        if body is None:
            empty = MarkedDict()
            empty.mark = body_mark
            return empty
        if isinstance(body, MarkedDict):
            return body
        self.error(
            f"the attributes of {what} must be a mapping, got {body!r}", body_mark, node_path, "a mapping"
        )
        return None

    def _name(self, body: MarkedDict, node_path: str, fallback: str) -> str:
        name = body.get("name", fallback)
        if not isinstance(name, str) or not name:
            self.error(
                f"name must be a non-empty string, got {name!r}",
                _value_mark(body, "name", body.mark),
                f"{node_path}.name",
                "a string",
            )
            return fallback
        return name

    def _bool(self, body: MarkedDict, key: str, node_path: str, default: bool) -> bool:
        value = body.get(key, default)
        if not isinstance(value, bool):
            self.error(
                f"'{key}' must be true or false, got {value!r}",
                _value_mark(body, key, body.mark),
                f"{node_path}.{key}",
                "true or false",
            )
            return default
        return value

    def _children(
        self, body: MarkedDict, node_path: str, mark: Mark, scope: Scope
    ) -> list[py_trees.behaviour.Behaviour] | None:
        if "children" not in body:
            self.error("missing 'children'", mark, node_path, expected="children: [node, ...]")
            return None
        raw = body["children"]
        cmark = _value_mark(body, "children", mark)
        if not isinstance(raw, list) or not raw:
            self.error(
                f"'children' must be a non-empty list of nodes, got {raw!r}",
                cmark,
                f"{node_path}.children",
                "a list of nodes",
            )
            return None
        built = [
            self.build(child, f"{node_path}.children[{i}]", _item_mark(raw, i, cmark), scope)
            for i, child in enumerate(raw)
        ]
        if any(c is None for c in built):
            return None
        return built  # type: ignore[return-value]

    def _composite(
        self,
        type_name: str,
        kind: str,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> py_trees.behaviour.Behaviour | None:
        if isinstance(body, list):  # shorthand: `- sequence: [a, b, c]`
            wrapped = MarkedDict(children=body)
            wrapped.mark = body_mark
            wrapped.key_marks = {"children": body_mark}
            wrapped.value_marks = {"children": body_mark}
            body = wrapped
        body = self._body(body, node_path, body_mark, f"a {type_name}")
        if body is None:
            return None
        if kind == "parallel":
            allowed = ["name", "policy", "synchronise", "selected", "children"]
        else:
            allowed = ["name", "memory", "children"]
        self._unknown_keys(body, allowed, node_path, f"a {type_name}", ["synchronize"])
        name = self._name(body, node_path, default_name or kind.capitalize())
        children = self._children(body, node_path, mark, scope)
        if kind == "sequence" or kind == "selector":
            memory_default = False if type_name.startswith("reactive") else MEMORY_DEFAULT[kind]
            memory = self._bool(body, "memory", node_path, memory_default)
            if children is None:
                return None
            cls = py_trees.composites.Sequence if kind == "sequence" else py_trees.composites.Selector
            return cls(name=name, memory=memory, children=children)
        # parallel
        policy_raw = body.get("policy", "success_on_all")
        pmark = _value_mark(body, "policy", mark)
        policy_name = None
        if isinstance(policy_raw, str):
            policy_name = {_norm(p): p for p in PARALLEL_POLICIES}.get(_norm(policy_raw))
        if policy_name is None:
            self.error(
                f"unknown parallel policy {policy_raw!r}",
                pmark,
                f"{node_path}.policy",
                expected="one of " + ", ".join(PARALLEL_POLICIES),
                suggestion=suggest(str(policy_raw), PARALLEL_POLICIES),
            )
            return None
        synchronise = self._bool(body, "synchronise", node_path, True)
        if policy_name == "success_on_one" and "synchronise" in body:
            self.error(
                "success_on_one has no 'synchronise' option",
                _key_mark(body, "synchronise", mark),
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
            selected_raw = body.get("selected")
            smark = _value_mark(body, "selected", mark)
            if not isinstance(selected_raw, list) or not selected_raw:
                self.error(
                    "success_on_selected needs 'selected': the names of the children that must succeed",
                    smark,
                    f"{node_path}.selected",
                    expected="a non-empty list of child names",
                )
                return None
            by_name = {c.name: c for c in children}
            picked = []
            for i, sel in enumerate(selected_raw):
                if not isinstance(sel, str) or sel not in by_name:
                    self.error(
                        f"no child named {sel!r}",
                        _item_mark(selected_raw, i, smark),
                        f"{node_path}.selected[{i}]",
                        expected="one of " + ", ".join(repr(n) for n in by_name),
                        suggestion=suggest(str(sel), by_name),
                    )
                else:
                    picked.append(by_name[sel])
            if len(picked) != len(selected_raw):
                return None
            policy = ParallelPolicy.SuccessOnSelected(children=picked, synchronise=synchronise)
        if "selected" in body and policy_name != "success_on_selected":
            self.error(
                "'selected' only applies to policy success_on_selected",
                _key_mark(body, "selected", mark),
                f"{node_path}.selected",
                expected="policy: success_on_selected",
            )
            return None
        return py_trees.composites.Parallel(name=name, policy=policy, children=children)

    def _decorator(
        self,
        type_name: str,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> py_trees.behaviour.Behaviour | None:
        spec = DECORATORS[type_name]
        body = self._body(body, node_path, body_mark, f"a {type_name} decorator")
        if body is None:
            return None
        allowed = ["name", "child", *spec.keys]
        self._unknown_keys(body, allowed, node_path, f"a {type_name} decorator")
        default = default_name or "".join(w.capitalize() for w in type_name.split("_"))
        name = self._name(body, node_path, default)
        kwargs: dict[str, Any] = {}
        ok = True
        for key in spec.keys:
            value, good = self._decorator_arg(type_name, key, body, node_path, mark)
            ok = ok and good
            kwargs.update(value)
        if "child" not in body:
            self.error(f"missing 'child' of {type_name}", mark, node_path, expected="child: <node>")
            return None
        child = self.build(body["child"], f"{node_path}.child", _value_mark(body, "child", mark), scope)
        if child is None or not ok:
            return None
        return spec.cls(name=name, child=child, **kwargs)

    def _decorator_arg(
        self, type_name: str, key: str, body: MarkedDict, node_path: str, mark: Mark
    ) -> tuple[dict[str, Any], bool]:
        vmark = _value_mark(body, key, mark)
        kpath = f"{node_path}.{key}"
        value = body.get(key)
        arg = DECORATOR_ARGS.get(key)
        if arg is not None:
            if key not in body and arg.field.required:
                self.error(f"missing '{key}' of {type_name}", mark, node_path, arg.missing)
                return {}, False
            given = body.get(key, arg.field.default)
            converted, problem = check_value(given, arg.field)
            if problem is not None or not arg.accept(converted):
                self.error(f"bad {key} {given!r}", vmark, kpath, arg.expected)
                return {}, False
            return {arg.keyword: arg.convert(converted)}, True
        if key == "policy":
            value = body.get(key, "on_completion")
            name = {_norm(p): p for p in ONESHOT_POLICIES}.get(_norm(str(value)))
            if name is None:
                self.error(
                    f"unknown one_shot policy {value!r}",
                    vmark,
                    kpath,
                    "one of " + ", ".join(ONESHOT_POLICIES),
                    suggest(str(value), ONESHOT_POLICIES),
                )
                return {}, False
            return {key: OneShotPolicy[name.upper()]}, True
        if key == "status":
            value = body.get(key, "SUCCESS")
            if not isinstance(value, str) or value.upper() not in STATUS_NAMES:
                self.error(f"bad status {value!r}", vmark, kpath, "one of " + ", ".join(STATUS_NAMES))
                return {}, False
            return {key: Status[value.upper()]}, True
        if key == "variable":
            if not isinstance(value, str) or not value:
                self.error(f"bad variable {value!r}", vmark, kpath, "a blackboard variable name")
                return {}, False
            return {"variable_name": value}, True
        if key == "condition":
            return self._guard_condition(body, node_path, mark)
        raise AssertionError(key)  # pragma: no cover

    def _guard_condition(self, body: MarkedDict, node_path: str, mark: Mark) -> tuple[dict[str, Any], bool]:
        kpath = f"{node_path}.condition"
        if "condition" not in body:
            self.error(
                "missing 'condition' of eternal_guard",
                mark,
                node_path,
                "condition: {variable: /flie/key, operator: '==', value: ...} or package.module:function",
            )
            return {}, False
        cond = body["condition"]
        cmark = _value_mark(body, "condition", mark)
        if isinstance(cond, str):
            module_name, _, attr = cond.partition(":")
            try:
                fn = getattr(importlib.import_module(module_name), attr)
                if not callable(fn):
                    raise TypeError("not callable")
            except (Exception, SystemExit) as exc:
                self.error(
                    f"cannot load condition {cond!r}: {exc}",
                    cmark,
                    kpath,
                    "an importable package.module:function",
                )
                return {}, False
            return {"condition": fn}, True
        if not isinstance(cond, MarkedDict):
            self.error(f"bad condition {cond!r}", cmark, kpath, "a mapping {variable, operator, value}")
            return {}, False
        self._unknown_keys(cond, ["variable", "operator", "value"], kpath, "a guard condition")
        variable = cond.get("variable")
        op = cond.get("operator", "==")
        ok = True
        if not isinstance(variable, str) or not variable:
            self.error(
                "the condition needs a 'variable'", cmark, f"{kpath}.variable", "a blackboard variable name"
            )
            ok = False
        if not isinstance(op, str) or op not in OPERATORS:
            self.error(
                f"unknown operator {op!r}",
                _value_mark(cond, "operator", cmark),
                f"{kpath}.operator",
                "one of " + ", ".join(OPERATORS),
            )
            ok = False
        if "value" not in cond:
            self.error("the condition needs a 'value'", cmark, f"{kpath}.value", "the value to compare with")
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

    # ------------------------------------------------------------------------------------------ subtrees
    def _subtree_call(
        self,
        subtree_id: str | None,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> py_trees.behaviour.Behaviour | None:
        if subtree_id is None and isinstance(body, str):  # `- subtree: FLIE`
            subtree_id, body = body, None
        body = self._body(body, node_path, body_mark, "a subtree call")
        if body is None:
            return None
        if subtree_id is None:
            subtree_id = body.get("id")
            if not isinstance(subtree_id, str):
                self.error(
                    "a subtree call needs 'id', the subtree's name",
                    mark,
                    f"{node_path}.id",
                    "id: <subtree name>",
                    None,
                )
                return None
        if subtree_id not in self.subtrees:  # `- subtree: Name` and `- subtree: {id: Name}` alike
            self.error(
                f"unknown subtree '{subtree_id}'",
                _value_mark(body, "id", body_mark) if "id" in body else body_mark,
                f"{node_path}.id",
                expected="a subtree defined in 'subtrees:' or an included file",
                suggestion=suggest(subtree_id, self.subtrees),
            )
            return None
        definition = self.subtrees[subtree_id]
        if subtree_id in scope.stack:
            chain = " -> ".join([*scope.stack[scope.stack.index(subtree_id) :], subtree_id])
            self.error(
                f"subtree recursion: {chain}", mark, node_path, expected="a subtree that does not call itself"
            )
            return None
        definition.used = True
        overrides = MarkedDict({k: v for k, v in body.items() if k not in ("id", "name", "remap")})
        overrides.mark = body.mark
        overrides.key_marks = {k: m for k, m in body.key_marks.items() if k in overrides}
        overrides.value_marks = {k: m for k, m in body.value_marks.items() if k in overrides}
        label = f"subtree {subtree_id} called at {mark}"
        params_layer = Layer(overrides, node_path, label)
        remap_layer = self._remap_layer(body, node_path, mark, label)
        new_scope = Scope(
            params=(params_layer, *scope.params, *[p for p in definition.params if p not in scope.params]),
            remaps=(
                *([remap_layer] if remap_layer else []),
                *scope.remaps,
                *[r for r in definition.remaps if r not in scope.remaps],
            ),
            stack=(*scope.stack, subtree_id),
            lenient=scope.lenient,
        )
        name = self._name(body, node_path, default_name or subtree_id)
        root = self.build(definition.body, definition.path, definition.mark, new_scope, default_name=name)
        self.check_layer(params_layer, f"subtree {subtree_id}", remap=False)
        if remap_layer:
            self.check_layer(remap_layer, f"subtree {subtree_id}", remap=True)
        if root is not None and "name" in body:
            root.name = name
        return root

    def _remap_layer(self, body: MarkedDict, node_path: str, mark: Mark, label: str) -> Layer | None:
        if "remap" not in body:
            return None
        raw = body["remap"]
        rmark = _value_mark(body, "remap", mark)
        if not isinstance(raw, MarkedDict):
            self.error(
                f"'remap' must be a mapping, got {raw!r}", rmark, f"{node_path}.remap", "{key: other_key}"
            )
            return None
        clean = MarkedDict()
        clean.mark = raw.mark
        for k, v in raw.items():
            if not isinstance(k, str) or not isinstance(v, str) or not v:
                self.error(
                    f"bad remapping {k!r}: {v!r}",
                    _key_mark(raw, k, rmark),
                    f"{node_path}.remap.{k}",
                    "key names as strings, e.g. cloud: /uav2/cloud",
                )
                continue
            ak = absolute_key(k)
            clean[ak] = absolute_key(v)
            clean.key_marks[ak] = _key_mark(raw, k, rmark)
            clean.value_marks[ak] = _value_mark(raw, k, rmark)
        return Layer(clean, f"{node_path}.remap", label)

    def check_layer(self, layer: Layer, where: str, remap: bool, fallback: set[str] | None = None) -> None:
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
                shown = key[len(NAMESPACE) + 1 :] if key.startswith(NAMESPACE + "/") else key
                candidates = {c[len(NAMESPACE) + 1 :] if c.startswith(NAMESPACE + "/") else c for c in pool}
            self.error(
                f"no behaviour in {where} declares the {kind} '{shown}'",
                _key_mark(layer.values, key, layer.values.mark),
                f"{layer.path}.{shown}",
                expected=f"a {kind} of a behaviour in {where}",
                suggestion=suggest(str(shown), candidates),
            )

    # ---------------------------------------------------------------------------------------- behaviours
    def _behaviour(
        self,
        node_type: NodeType,
        body: Any,
        node_path: str,
        mark: Mark,
        body_mark: Mark,
        scope: Scope,
        default_name: str | None,
    ) -> py_trees.behaviour.Behaviour | None:
        body = self._body(body, node_path, body_mark, node_type.name)
        if body is None:
            return None
        self.used_types.add(node_type.name)
        declared = node_type.parameter_names
        reserved = ["name", "remap"] if node_type.remappable else ["name"]
        for key in body:
            if key not in declared and key not in reserved:
                self.error(
                    f"unknown parameter '{key}' of {node_type.name}",
                    _key_mark(body, key, body.mark),
                    f"{node_path}.{key}",
                    expected=("one of " + ", ".join(declared + reserved)),
                    suggestion=suggest(str(key), declared + reserved),
                )
        name = self._name(body, node_path, default_name or node_type.name.rpartition(":")[2])
        values: dict[str, Any] = {}
        ok = True
        layers = [
            *scope.params,
            *([self.mission_parameters] if self.mission_parameters else []),
            *([self.fallback_parameters] if self.fallback_parameters else []),
        ]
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
                        self.error(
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
            vmark = _value_mark(container, spec.name, mark)
            converted, problem = _validate(spec, value)
            if problem is not None:
                ok = False
                if label:  # an inherited value: report it once, where it is written
                    if (vmark, vpath) in self._inherited_errors:
                        continue
                    self._inherited_errors.add((vmark, vpath))
                via = f" (inherited by {node_type.name} at {mark})" if label else ""
                self.error(
                    f"bad value for parameter '{spec.name}' of {node_type.name}: {problem}{via}",
                    vmark,
                    vpath,
                    expected=getattr(spec, "expected", None),
                )
                ok = False
                continue
            values[spec.name] = converted
        remappings = self._remappings(node_type, body, node_path, mark, scope)
        if remappings is None:
            ok = False
        if not ok:
            return None
        try:
            return node_type.factory(name=name, remappings=remappings or None, **values)
        except Exception as exc:
            self.error(
                f"{node_type.name} could not be built: {type(exc).__name__}: {exc}",
                mark,
                node_path,
                expected=f"parameters that {node_type.name} accepts",
            )
            return None

    def _remappings(
        self, node_type: NodeType, body: MarkedDict, node_path: str, mark: Mark, scope: Scope
    ) -> dict[str, str] | None:
        """The node's own remaps composed with the enclosing subtrees' (inner first); None on error."""
        own = self._remap_layer(body, node_path, mark, node_type.name) if "remap" in body else None
        if "remap" in body and own is None:
            return None
        keys = node_type.keys
        if own is not None and keys is not None:
            bad = [k for k in own.values if k not in keys]
            for k in bad:
                short = [c[len(NAMESPACE) + 1 :] if c.startswith(NAMESPACE + "/") else c for c in keys]
                shown = k[len(NAMESPACE) + 1 :] if k.startswith(NAMESPACE + "/") else k
                self.error(
                    f"{node_type.name} has no blackboard key '{shown}'",
                    _key_mark(own.values, k, mark),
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
