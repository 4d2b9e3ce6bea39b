"""One way to turn a YAML mapping into checked values or a dataclass: the fields of a section.

A :class:`Field` is one key: its type, unit, range or choices, default and meaning. :func:`check_fields`
checks a mapping against fields (unknown keys with the nearest valid name, missing required keys, each
value converted and range-checked, defaults filled), collecting every :class:`MissionError` instead of
stopping at the first. :func:`dataclass_fields` reads the fields of a parameter dataclass (its ``metadata``
may declare ``unit``, ``minimum``, ``maximum``, ``choices`` and ``doc``), and :func:`build` makes the
dataclass itself, nested parameter dataclasses included, so a backend's parameters, the ``safety:`` and
``faults:`` sections and a world's options are checked by the same code and say the same things.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from flie_bt.config.errors import Mark, MissionError, suggest
from flie_bt.config.marked_yaml import plain

NO_DEFAULT: Any = object()
"""Default of a field that must be given."""


@dataclass(frozen=True)
class Field:
    """One key of a section: its type, unit, range and meaning."""

    name: str
    type: Any
    default: Any = NO_DEFAULT
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None
    doc: str = ""
    length: int | tuple[int, ...] | None = None  # list fields: how many numbers (3; (2, 3): xy or xyz)
    nullable: bool = False  # null (None) is a valid value: "not set"
    numeric_strings: bool = True  # "1e-3" is a number (YAML 1.1 reads exponents without a dot as strings)
    integral_floats: bool = False  # 3.0 is the integer 3

    @property
    def required(self) -> bool:
        """True when the key must be given."""
        return self.default is NO_DEFAULT

    @property
    def expected(self) -> str:
        """What a valid value looks like, for messages."""
        return describe(self)

    def validate(self, value: Any) -> Any:
        """``value`` converted, or ValueError saying why not (the same contract as behaviour Parameters)."""
        converted, problem = check_value(value, self)
        if problem is not None:
            raise ValueError(problem)
        return converted


def _type_name(t: Any) -> str:
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string", list: "a list"}
    if t in names:
        return names[t]
    if t is tuple:
        return "a list"
    if t is dict or dataclasses.is_dataclass(t):
        return "a mapping"
    if t is object or t is Any:
        return "any value"
    return f"a {getattr(t, '__name__', str(t))}"


def _bound(x: float) -> str:
    """A bound as messages print it: integers in full (a seed's 2147483647), other numbers short."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def describe(spec: Any) -> str:
    """What a valid value looks like: ``a number in [0.1, 5] m``."""
    choices = getattr(spec, "choices", None)
    if choices:
        return "one of " + ", ".join(repr(c) for c in choices)
    text = _type_name(getattr(spec, "type", object))
    lengths = _lengths(spec)
    if lengths:
        text = f"a list of {' or '.join(str(n) for n in lengths)} numbers"
    lo, hi = getattr(spec, "minimum", None), getattr(spec, "maximum", None)
    if lo is not None and hi is not None:
        text += f" in [{_bound(lo)}, {_bound(hi)}]"
    elif lo is not None:
        text += f" >= {_bound(lo)}"
    elif hi is not None:
        text += f" <= {_bound(hi)}"
    unit = getattr(spec, "unit", "")
    if unit:
        text += f" {unit}"
    if getattr(spec, "nullable", False):
        text += " (or null)"
    return text


def _lengths(spec: Any) -> tuple[int, ...]:
    """The lengths a vector field may have (none for other fields)."""
    length = getattr(spec, "length", None)
    if length is None:
        return ()
    return (length,) if isinstance(length, int) else tuple(length)


def _number(value: Any, kind: type, strings: bool, integral_floats: bool) -> tuple[Any, str | None]:
    """(``value`` as ``kind``, None) or (``value``, why: "" for the wrong type, else the reason).

    ``strings``: a numeric string is a number (PyYAML reads ``1e-3`` as one); ``integral_floats``: 3.0
    is the integer 3."""
    if isinstance(value, bool):
        return value, ""
    if strings and kind is float and isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return value, ""
    if not isinstance(value, int | float):
        return value, ""
    if kind is int:
        if isinstance(value, float):
            if not integral_floats:
                return value, ""
            if not value.is_integer():
                return value, "not an integer"
            value = int(value)
        return value, None
    try:
        value = float(value)
    except OverflowError:  # 10**400
        return value, "too large"
    return (value, None) if math.isfinite(value) else (value, "not finite")


def _outside(value: float, spec: Any) -> str | None:
    lo, hi = getattr(spec, "minimum", None), getattr(spec, "maximum", None)
    if lo is not None and value < lo:
        return f"below minimum {_bound(lo)}"
    if hi is not None and value > hi:
        return f"above maximum {_bound(hi)}"
    return None


def check_value(value: Any, spec: Any) -> tuple[Any, str | None]:
    """Check ``value`` against ``spec``; returns (the value, converted), None) or (value, problem).

    ``spec`` is anything with ``type`` and optionally ``minimum``, ``maximum``, ``choices``, ``length``
    (a vector of numbers, bounds applying to each; a tuple of lengths for a choice of them),
    ``nullable``, ``numeric_strings`` (default true) and ``integral_floats`` (default false): a
    :class:`Field` or a behaviour's Parameter.
    """
    t = getattr(spec, "type", object)
    if value is None and getattr(spec, "nullable", False):
        return value, None
    strings = getattr(spec, "numeric_strings", True)
    integral = getattr(spec, "integral_floats", False)

    def problem(why: str = "") -> tuple[Any, str]:
        return value, f"got {value!r}" + (f" ({why})" if why else "")

    result: Any = value
    if t in (float, int):
        result, why = _number(value, t, strings, integral)
        if why is not None:
            return problem(why)
        why = _outside(result, spec)
        if why is not None:
            return value, f"got {result!r} ({why})"  # as converted: 0 -> 0.0 for a number
    elif t is bool or t is str:
        if not isinstance(value, t):
            return problem()
    elif t in (list, tuple):
        if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
            return problem()
        items = list(value)
        lengths = _lengths(spec)
        if lengths:
            needs = f"needs {' or '.join(str(n) for n in lengths)} finite numbers"
            if len(items) not in lengths:
                return problem(needs)
            for i, item in enumerate(items):
                items[i], why = _number(item, float, strings, False)
                if why is not None:
                    return problem(needs)
                why = _outside(items[i], spec)
                if why is not None:
                    return problem(f"element {i} {why}")
        result = tuple(items) if t is tuple else items
    elif t is dict:
        if not isinstance(value, Mapping):
            return problem()
    elif t is object or t is Any:
        pass
    elif isinstance(t, type) and not isinstance(value, t):
        try:
            result = t(value)  # e.g. an enum from its value
        except Exception:
            return problem()
    choices = getattr(spec, "choices", None)
    if choices is not None and result not in choices:
        return problem("not an allowed choice")
    return result, None


def dataclass_fields(cls: type) -> tuple[Field, ...]:
    """Fields of a parameter dataclass: numbers, bools, strings, fixed-length tuples of numbers, ``X |
    None`` (nullable) and nested parameter dataclasses (checked as a sub-mapping).

    A field's ``metadata`` may declare ``unit``, ``minimum``, ``maximum``, ``doc`` and ``choices``.
    """
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        hint = hints.get(f.name, object)
        origin, args = typing.get_origin(hint), typing.get_args(hint)
        nullable = origin in (typing.Union, types.UnionType) and type(None) in args
        if nullable:  # X | None: check X, accept null
            rest = tuple(a for a in args if a is not type(None))
            hint = rest[0] if len(rest) == 1 else object
            origin, args = typing.get_origin(hint), typing.get_args(hint)
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = NO_DEFAULT
        meta = {k: f.metadata[k] for k in ("unit", "minimum", "maximum", "doc", "choices") if k in f.metadata}
        meta = {k: v for k, v in meta.items() if v is not None}  # declared bounds, units, choices
        meta["nullable"] = nullable
        if hint in (float, int, bool, str) or (isinstance(hint, type) and dataclasses.is_dataclass(hint)):
            out.append(Field(f.name, hint, default, **meta))
        elif origin is tuple and args and Ellipsis not in args:
            out.append(Field(f.name, list, default, length=len(args), **meta))
        else:
            out.append(Field(f.name, object, default, **meta))
    return tuple(out)


def value_mark(node: Any, key: Any, fallback: Mark | None) -> Mark | None:
    """Where the value of ``key`` is written in ``node`` (a MarkedDict), else ``fallback``."""
    return getattr(node, "value_marks", {}).get(key, getattr(node, "mark", fallback))


def key_mark(node: Any, key: Any, fallback: Mark | None) -> Mark | None:
    """Where ``key`` itself is written in ``node``, else ``fallback``."""
    return getattr(node, "key_marks", {}).get(key, getattr(node, "mark", fallback))


def item_mark(node: Any, index: int, fallback: Mark | None) -> Mark | None:
    """Where item ``index`` of ``node`` (a MarkedList) is written, else ``fallback``."""
    marks = getattr(node, "item_marks", ())
    return marks[index] if index < len(marks) else getattr(node, "mark", fallback)


def check_fields(
    raw: Any,
    fields: tuple[Field, ...],
    path: str,
    mark: Mark | None,
    errors: list[MissionError],
    *,
    open_keys: bool = False,
    fill_defaults: bool = True,
    ignore: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Check a section mapping against its fields; returns the converted values (defaults filled when
    ``fill_defaults``), appending one located error per problem to ``errors``.

    ``open_keys`` passes unknown keys through unchecked; keys in ``ignore`` belong to someone else (the run
    loop, a nested section) and are skipped, but named in the list of valid keys.
    """
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        what = f"'{path}'" if path else "the file"
        errors.append(MissionError(f"{what} must be a mapping, got {raw!r}", mark, path, "a mapping of keys"))
        return {}
    by_name = {f.name: f for f in fields}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key in ignore:
            continue
        kpath = f"{path}.{key}" if path else str(key)
        spec = by_name.get(key)
        if spec is None:
            if open_keys:
                out[key] = plain(value)
                continue
            known = [*by_name, *ignore]
            errors.append(
                MissionError(
                    f"unknown key '{key}' in {path}" if path else f"unknown key '{key}'",
                    key_mark(raw, key, mark),
                    kpath,
                    "one of " + ", ".join(known),
                    suggest(str(key), known),
                )
            )
            continue
        vmark = value_mark(raw, key, mark)
        if isinstance(spec.type, type) and dataclasses.is_dataclass(spec.type):
            if value is None and spec.nullable:
                out[key] = None
            else:
                built = build(spec.type, value, kpath, vmark, errors)
                if built is not None:
                    out[key] = built
            continue
        converted, problem = check_value(plain(value), spec)
        if problem is not None:
            near = (
                suggest(value, [str(c) for c in spec.choices])
                if spec.choices and isinstance(value, str)
                else None
            )
            errors.append(
                MissionError(f"expected {spec.expected}, {problem}", vmark, kpath, spec.expected, near)
            )
            continue
        out[key] = converted
    for spec in fields:
        if spec.name not in out and spec.name not in raw:
            if spec.required:
                where = f" in {path}" if path else ""
                errors.append(
                    MissionError(
                        f"missing required key '{spec.name}'{where}",
                        mark,
                        path,
                        f"{spec.name}: {spec.expected}",
                    )
                )
            elif fill_defaults:
                out[spec.name] = spec.default
    return out


def build(
    cls: type,
    raw: Any,
    path: str,
    mark: Mark | None,
    errors: list[MissionError],
    ignore: tuple[str, ...] = (),
) -> Any:
    """An instance of parameter dataclass ``cls`` from a mapping of its field names (null or absent:
    the defaults), or None with the problems appended to ``errors``; the dataclass's own checks
    (``__post_init__``) are reported at the mapping."""
    if raw is None:
        return cls()
    found = len(errors)
    values = check_fields(raw, dataclass_fields(cls), path, mark, errors, fill_defaults=False, ignore=ignore)
    if len(errors) > found:
        return None
    vectors = {f.name for f in dataclass_fields(cls) if f.length is not None}
    values = {k: tuple(v) if k in vectors and isinstance(v, list) else v for k, v in values.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        errors.append(MissionError(str(exc), getattr(raw, "mark", mark), path))
        return None
