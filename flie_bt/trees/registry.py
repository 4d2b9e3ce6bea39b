"""The names a mission file may use for behaviours, and what each one declares.

A :class:`NodeType` is what the loader needs to check a behaviour node before building it: the declared
parameters (type, unit, range, default or required) and a factory. The default registry holds

- the FLIE behaviours, ``flie_bt.behaviours.BEHAVIOURS`` (name -> class, each declaring ``PARAMETERS``);
- py_trees' own simple behaviours (``Success``, ``Failure``, ``Running``, ``TickCounter``,
  ``CheckBlackboardVariableValue``, ...), with their constructor arguments declared here;
- on demand, users' own classes named ``package.module:Class``: a class declaring ``PARAMETERS`` is
  checked like a FLIE behaviour, any other ``py_trees.behaviour.Behaviour`` subclass by the keyword
  arguments of its constructor (types from simple annotations).
"""

from __future__ import annotations

import importlib
import inspect
import operator
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import py_trees

from flie_bt.behaviours.checks import CheckBlackboardVariableValue, WaitForBlackboardVariableValue
from flie_bt.config.fields import NO_DEFAULT as _NO_DEFAULT
from flie_bt.config.fields import Field

try:
    from flie_bt.behaviours.parameters import REQUIRED
except ImportError:  # pragma: no cover - only while the behaviours package is being written
    REQUIRED = _NO_DEFAULT

Factory = Callable[..., py_trees.behaviour.Behaviour]


def is_required(spec: Any) -> bool:
    """True when a parameter has no default and must be given."""
    if hasattr(spec, "required"):
        return bool(spec.required)
    default = getattr(spec, "default", _NO_DEFAULT)
    return default is REQUIRED or default is _NO_DEFAULT or default is inspect.Parameter.empty


@dataclass(frozen=True)
class NodeType:
    """A behaviour a mission may name: its declared parameters and how to build it.

    ``factory(name=..., remappings=..., **parameters)`` returns the behaviour; ``remappable`` says whether
    the node accepts ``remap:`` (FLIE behaviours do; py_trees' own do not). ``keys`` lists the blackboard
    keys the class declares, when it says so, to check ``remap:`` against.
    """

    name: str
    parameters: tuple[Any, ...]
    factory: Factory
    doc: str = ""
    remappable: bool = False
    keys: tuple[str, ...] | None = None
    origin: str = ""

    def parameter(self, name: str) -> Any | None:
        """The declared parameter called ``name``, or None."""
        for p in self.parameters:
            if p.name == name:
                return p
        return None

    @property
    def parameter_names(self) -> list[str]:
        """The declared parameters' names, in declaration order."""
        return [p.name for p in self.parameters]


def _first_line(text: str | None) -> str:
    return (inspect.cleandoc(text).splitlines() or [""])[0] if text else ""


def _class_keys(cls: type) -> tuple[str, ...] | None:
    """Absolute blackboard keys a FLIE behaviour class declares (``READS`` + ``WRITES``), if it does."""
    if not (hasattr(cls, "READS") or hasattr(cls, "WRITES")):
        return None
    keys = (*getattr(cls, "READS", ()), *getattr(cls, "WRITES", ()))
    return tuple(dict.fromkeys(str(getattr(k, "name", k)) for k in keys))


def from_flie_class(name: str, cls: type, origin: str = "") -> NodeType:
    """A NodeType for a class declaring ``PARAMETERS`` (the FLIE behaviour convention)."""

    def factory(name: str, remappings: Mapping[str, str] | None = None, **params: Any) -> Any:
        if remappings:
            return cls(name=name, remappings=dict(remappings), **params)
        return cls(name=name, **params)

    return NodeType(
        name=name,
        parameters=tuple(cls.PARAMETERS),  # type: ignore[attr-defined]
        factory=factory,
        doc=_first_line(cls.__doc__),
        remappable=True,
        keys=_class_keys(cls),
        origin=origin or f"{cls.__module__}:{cls.__qualname__}",
    )


_SIMPLE_TYPES = (bool, int, float, str, list, tuple, dict)


def from_plain_class(name: str, cls: type, origin: str = "") -> NodeType:
    """A NodeType for any py_trees behaviour class, its parameters read from its constructor."""
    params: list[Field] = []
    try:
        signature = inspect.signature(cls.__init__)
        hints = {}
        try:
            import typing

            hints = typing.get_type_hints(cls.__init__)
        except Exception:
            hints = {}
        for p in list(signature.parameters.values())[1:]:
            if p.name == "name" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            hint = hints.get(p.name, object)
            ptype = hint if hint in _SIMPLE_TYPES else object
            default = _NO_DEFAULT if p.default is p.empty else p.default
            params.append(Field(p.name, ptype, default))
    except (TypeError, ValueError):
        pass

    def factory(name: str, remappings: Mapping[str, str] | None = None, **kwargs: Any) -> Any:
        return cls(name=name, **kwargs)

    return NodeType(name, tuple(params), factory, _first_line(cls.__doc__), origin=origin)


def resolve_dotted(spec: str) -> NodeType:
    """Import ``package.module:Class`` and describe it; raises ImportError/AttributeError/TypeError."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ImportError(f"'{spec}' is not of the form package.module:Class")
    module = importlib.import_module(module_name)
    obj: Any = module
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not (inspect.isclass(obj) and issubclass(obj, py_trees.behaviour.Behaviour)):
        raise TypeError(f"'{spec}' is not a py_trees.behaviour.Behaviour subclass")
    if hasattr(obj, "PARAMETERS"):
        return from_flie_class(spec, obj, origin=spec)
    return from_plain_class(spec, obj, origin=spec)


# ---------------------------------------------------------------- py_trees' own simple behaviours

STATUS_NAMES = ("SUCCESS", "FAILURE", "RUNNING")

OPERATORS: dict[str, Callable[[Any, Any], bool]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "eq": operator.eq,
    "ne": operator.ne,
    "lt": operator.lt,
    "le": operator.le,
    "gt": operator.gt,
    "ge": operator.ge,
}


def _status(name: str) -> py_trees.common.Status:
    return py_trees.common.Status[name]


def _comparison(variable: str, op: str, value: Any) -> py_trees.common.ComparisonExpression:
    """The py_trees comparison a blackboard check node tests."""
    return py_trees.common.ComparisonExpression(variable=variable, value=value, operator=OPERATORS[op])


_VAR = Field("variable", str, doc="blackboard variable, e.g. /flie/engaged")
_OP = Field("operator", str, "==", choices=tuple(OPERATORS), doc="comparison")
_VALUE = Field("value", object, doc="the value to compare with")
_B = py_trees.behaviours


def _builtin_types() -> list[NodeType]:
    def simple(cls: type) -> Factory:
        return lambda name, remappings=None: cls(name=name)

    return [
        NodeType("Success", (), simple(_B.Success), "always SUCCESS", origin="py_trees"),
        NodeType("Failure", (), simple(_B.Failure), "always FAILURE", origin="py_trees"),
        NodeType("Running", (), simple(_B.Running), "always RUNNING", origin="py_trees"),
        NodeType("Dummy", (), simple(_B.Dummy), "crash-test dummy, always SUCCESS", origin="py_trees"),
        NodeType(
            "Periodic",
            (Field("n", int, minimum=1, doc="ticks per status"),),
            lambda name, remappings=None, n=1: _B.Periodic(name=name, n=n),
            "RUNNING, SUCCESS, FAILURE, n ticks each, round and round",
            origin="py_trees",
        ),
        NodeType(
            "SuccessEveryN",
            (Field("n", int, minimum=1),),
            lambda name, remappings=None, n=1: _B.SuccessEveryN(name=name, n=n),
            "SUCCESS every n ticks, FAILURE otherwise",
            origin="py_trees",
        ),
        NodeType(
            "TickCounter",
            (
                Field("duration", int, minimum=0, doc="ticks of RUNNING"),
                Field("completion_status", str, "SUCCESS", choices=STATUS_NAMES),
            ),
            lambda name, remappings=None, duration=0, completion_status="SUCCESS": _B.TickCounter(
                name=name, duration=duration, completion_status=_status(completion_status)
            ),
            "RUNNING for duration ticks, then completion_status",
            origin="py_trees",
        ),
        NodeType(
            "CheckBlackboardVariableExists",
            (_VAR,),
            lambda name, remappings=None, variable="": _B.CheckBlackboardVariableExists(
                name=name, variable_name=variable
            ),
            "SUCCESS when the variable exists, else FAILURE",
            origin="py_trees",
        ),
        NodeType(
            "WaitForBlackboardVariable",
            (_VAR,),
            lambda name, remappings=None, variable="": _B.WaitForBlackboardVariable(
                name=name, variable_name=variable
            ),
            "RUNNING until the variable exists, then SUCCESS",
            origin="py_trees",
        ),
        NodeType(
            "SetBlackboardVariable",
            (_VAR, _VALUE, Field("overwrite", bool, True)),
            lambda name, remappings=None, variable="", value=None, overwrite=True: _B.SetBlackboardVariable(
                name=name, variable_name=variable, variable_value=value, overwrite=overwrite
            ),
            "set a blackboard variable, SUCCESS",
            origin="py_trees",
        ),
        NodeType(
            "UnsetBlackboardVariable",
            (_VAR,),
            lambda name, remappings=None, variable="": _B.UnsetBlackboardVariable(name=name, key=variable),
            "remove a blackboard variable, SUCCESS",
            origin="py_trees",
        ),
        NodeType(
            "CheckBlackboardVariableValue",
            (_VAR, _OP, _VALUE),
            lambda name, remappings=None, variable="", operator="==", value=None: (
                CheckBlackboardVariableValue(name=name, check=_comparison(variable, operator, value))
            ),
            "SUCCESS when `variable operator value` holds, else FAILURE",
            origin="py_trees",
        ),
        NodeType(
            "WaitForBlackboardVariableValue",
            (_VAR, _OP, _VALUE),
            lambda name, remappings=None, variable="", operator="==", value=None: (
                WaitForBlackboardVariableValue(name=name, check=_comparison(variable, operator, value))
            ),
            "RUNNING until `variable operator value` holds, then SUCCESS",
            origin="py_trees",
        ),
        NodeType(
            "BlackboardToStatus",
            (_VAR,),
            lambda name, remappings=None, variable="": _B.BlackboardToStatus(
                name=name, variable_name=variable
            ),
            "the status stored in a blackboard variable",
            origin="py_trees",
        ),
    ]


@dataclass
class Registry:
    """Name -> NodeType. ``get`` also resolves ``package.module:Class`` on first use."""

    types: dict[str, NodeType] = field(default_factory=dict)

    def register(self, node_type: NodeType) -> None:
        """Add (or replace) a node type."""
        self.types[node_type.name] = node_type

    def register_class(self, name: str, cls: type) -> None:
        """Add a behaviour class under ``name``."""
        if hasattr(cls, "PARAMETERS"):
            self.register(from_flie_class(name, cls))
        else:
            self.register(from_plain_class(name, cls))

    def __contains__(self, name: object) -> bool:
        return name in self.types

    def get(self, name: str) -> NodeType:
        """The node type called ``name``; a ``module:Class`` name is imported; KeyError if unknown."""
        if name in self.types:
            return self.types[name]
        if ":" in name:
            node_type = resolve_dotted(name)
            self.types[name] = node_type
            return node_type
        raise KeyError(name)

    def names(self) -> list[str]:
        """Registered names (without dotted ones), sorted."""
        return sorted(n for n in self.types if ":" not in n)

    def all_parameter_names(self) -> set[str]:
        """Every parameter name any registered behaviour declares."""
        return {p.name for t in self.types.values() for p in t.parameters}


def flie_behaviours() -> Mapping[str, type]:
    """``flie_bt.behaviours.BEHAVIOURS`` (empty while the package is incomplete)."""
    try:
        from flie_bt.behaviours import BEHAVIOURS
    except ImportError:  # pragma: no cover - during development only
        return {}
    return BEHAVIOURS


def default_registry(extra: Mapping[str, type] | Iterable[NodeType] | None = None) -> Registry:
    """py_trees' simple behaviours, the FLIE behaviours, and ``extra`` (name -> class, or NodeTypes)."""
    registry = Registry()
    for node_type in _builtin_types():
        registry.register(node_type)
    for name, cls in flie_behaviours().items():
        registry.register_class(name, cls)
    if extra is not None:
        if isinstance(extra, Mapping):
            for name, cls in extra.items():
                registry.register_class(name, cls)
        else:
            for node_type in extra:
                registry.register(node_type)
    return registry
