"""Declared, validated behaviour parameters.

Every FLIE behaviour lists what it can be configured with in a class attribute
``PARAMETERS: tuple[Parameter, ...]``. The same declaration serves three readers:

- the constructor (``Cls(name, remappings, **parameters)``), which fills defaults and rejects bad values,
- the YAML loader (``flie_bt.trees``), which validates a mission file before building anything and can name
  the nearest valid parameter for a misspelt one (:func:`suggest`),
- the documentation (:func:`markdown_table`), so the reference cannot drift from the code.

Supported types: ``float`` (ints are accepted and converted), ``int`` (bools are rejected), ``bool``,
``str``, and ``tuple`` for fixed-length numeric vectors (``length`` elements, each converted to float), e.g.
a position. A parameter whose default is ``None`` is optional: ``None`` means "not given".
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any


class _Required:
    """Sentinel type of :data:`REQUIRED` (a parameter without a default)."""

    _instance: _Required | None = None

    def __new__(cls) -> _Required:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "REQUIRED"

    def __bool__(self) -> bool:
        return False


REQUIRED: Any = _Required()
"""Default of a parameter that the user must give."""

_TYPES = (float, int, bool, str, tuple)


class ParameterError(ValueError):
    """A parameter value (or name) is not what the behaviour declares.

    ``parameter`` is the offending name, ``expected`` a short human description of what was expected
    (e.g. ``"float in [0, 5] m"``), so loaders can wrap the message with their own file location.
    """

    def __init__(self, message: str, parameter: str = "", expected: str = "") -> None:
        super().__init__(message)
        self.parameter = parameter
        self.expected = expected


@dataclass(frozen=True)
class Parameter:
    """One configurable value of a behaviour.

    Args:
        name: keyword used in the constructor and in YAML (snake_case).
        type: one of ``float``, ``int``, ``bool``, ``str``, ``tuple`` (numeric vector of ``length``).
        default: value used when the parameter is not given; :data:`REQUIRED` if it must be given;
            ``None`` for an optional parameter ("not given").
        unit: SI unit for the docs and messages ("m", "s", "rad", "deg", "m/s", ...), "" if unitless.
        minimum, maximum: inclusive bounds for numbers (for tuples, applied to each element).
        choices: allowed values (e.g. for strings).
        doc: one sentence for the reference.
        length: number of elements of a ``tuple`` parameter (e.g. 3 for a position).
    """

    name: str
    type: type
    default: Any = REQUIRED
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None
    doc: str = ""
    length: int | None = None

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise TypeError(f"parameter '{self.name}': unsupported type {self.type!r}")
        if self.type is tuple and self.length is None:
            raise TypeError(f"parameter '{self.name}': a tuple parameter needs a length")
        if self.default is not REQUIRED and self.default is not None:
            object.__setattr__(self, "default", self.validate(self.default))

    @property
    def required(self) -> bool:
        """True when the user must give a value."""
        return self.default is REQUIRED

    @property
    def type_name(self) -> str:
        """Short type description for messages and docs, e.g. ``float`` or ``tuple[float x3]``."""
        if self.type is tuple:
            return f"tuple[float x{self.length}]"
        return self.type.__name__

    @property
    def expected(self) -> str:
        """Human description of an acceptable value, e.g. ``float in [0, 5] m``."""
        text = self.type_name
        if self.choices is not None:
            text += " one of " + ", ".join(repr(c) for c in self.choices)
        if self.minimum is not None or self.maximum is not None:
            lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:g}"
            text += f" in [{lo}, {hi}]"
        if self.unit:
            text += f" {self.unit}"
        if self.default is None:
            text += " (or null)"
        return text

    def _error(self, value: Any, why: str = "") -> ParameterError:
        detail = f" ({why})" if why else ""
        return ParameterError(
            f"parameter '{self.name}': expected {self.expected}, got {value!r}{detail}",
            parameter=self.name,
            expected=self.expected,
        )

    def _number(self, value: Any, kind: type) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self._error(value)
        if kind is int:
            if isinstance(value, float):
                if not value.is_integer():
                    raise self._error(value, "not an integer")
                value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise self._error(value, "not finite")
        if self.minimum is not None and value < self.minimum:
            raise self._error(value, f"below minimum {self.minimum:g}")
        if self.maximum is not None and value > self.maximum:
            raise self._error(value, f"above maximum {self.maximum:g}")
        return value

    def validate(self, value: Any) -> Any:
        """Return ``value`` converted to the declared type, or raise :class:`ParameterError`."""
        if value is None:
            if self.default is None:
                return None
            raise self._error(value)
        if self.type is bool:
            if not isinstance(value, bool):
                raise self._error(value)
            result: Any = value
        elif self.type is str:
            if not isinstance(value, str):
                raise self._error(value)
            result = value
        elif self.type is tuple:
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise self._error(value)
            items = list(value)
            if len(items) != self.length:
                raise self._error(value, f"needs {self.length} elements")
            result = tuple(float(self._number(v, float)) for v in items)
        else:
            result = self._number(value, self.type)
        if self.choices is not None and result not in self.choices:
            raise self._error(value, "not an allowed choice")
        return result


def suggest(name: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to a misspelt ``name``, or None when nothing is close."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return matches[0] if matches else None


def resolve(
    parameters: Sequence[Parameter], given: Mapping[str, Any], owner: str = "behaviour"
) -> dict[str, Any]:
    """Validate ``given`` against ``parameters`` and fill defaults.

    Raises :class:`ParameterError` for an unknown name (suggesting the nearest declared one), a missing
    required parameter, or a bad value.
    """
    declared = {p.name: p for p in parameters}
    for key in given:
        if key not in declared:
            hint = suggest(key, declared)
            tail = f"; did you mean '{hint}'?" if hint else ""
            valid = ", ".join(sorted(declared)) or "none"
            raise ParameterError(
                f"{owner}: unknown parameter '{key}'{tail} (valid: {valid})",
                parameter=key,
                expected=f"one of {valid}",
            )
    values: dict[str, Any] = {}
    for p in parameters:
        if p.name in given:
            try:
                values[p.name] = p.validate(given[p.name])
            except ParameterError as error:
                raise ParameterError(f"{owner}: {error}", p.name, p.expected) from None
        elif p.required:
            raise ParameterError(
                f"{owner}: missing required parameter '{p.name}' ({p.expected})", p.name, p.expected
            )
        else:
            values[p.name] = p.default
    return values


def markdown_table(parameters: Sequence[Parameter]) -> str:
    """The parameters as a Markdown table (name, type, default, unit, range, description)."""
    lines = ["| parameter | type | default | unit | range | description |", "|---|---|---|---|---|---|"]
    for p in parameters:
        default = "**required**" if p.required else ("—" if p.default is None else f"`{p.default!r}`")
        if p.choices is not None:
            span = ", ".join(repr(c) for c in p.choices)
        elif p.minimum is not None or p.maximum is not None:
            lo = "" if p.minimum is None else f"{p.minimum:g}"
            hi = "" if p.maximum is None else f"{p.maximum:g}"
            span = f"[{lo}, {hi}]"
        else:
            span = ""
        doc = p.doc.replace("|", "\\|")
        lines.append(f"| `{p.name}` | {p.type_name} | {default} | {p.unit} | {span} | {doc} |")
    return "\n".join(lines)
