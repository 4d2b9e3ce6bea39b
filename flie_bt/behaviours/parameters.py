"""Declared, validated behaviour parameters.

Every FLIE behaviour lists what it can be configured with in a class attribute
``PARAMETERS: tuple[Parameter, ...]``. The same declaration serves three readers:

- the constructor (``Cls(name, remappings, **parameters)``), which fills defaults and rejects bad values,
- the YAML loader (``flie_bt.trees``), which validates a mission file before building anything and can name
  the nearest valid parameter for a misspelt one (:func:`flie_bt.config.errors.suggest`),
- the documentation (:func:`markdown_table`), so the reference cannot drift from the code.

Supported types: ``float`` (ints are accepted and converted), ``int`` (bools are rejected), ``bool``,
``str``, and ``tuple`` for fixed-length numeric vectors (``length`` elements, each converted to float), e.g.
a position. A parameter whose default is ``None`` is optional: ``None`` means "not given". Values are
checked by :func:`flie_bt.config.fields.check_value`, the check mission sections and backend parameters use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from flie_bt.config.errors import suggest
from flie_bt.config.fields import check_value

__all__ = ["REQUIRED", "Parameter", "ParameterError", "markdown_table", "resolve", "suggest"]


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

    #: How a behaviour parameter reads numbers (flie_bt.config.fields.check_value): 3.0 is the integer
    #: 3; a string is never a number here (the mission loader converts YAML's ``1e-3`` before).
    integral_floats: ClassVar[bool] = True
    numeric_strings: ClassVar[bool] = False

    @property
    def nullable(self) -> bool:
        """True when ``None`` ("not given") is a valid value: the default is None."""
        return self.default is None

    def validate(self, value: Any) -> Any:
        """Return ``value`` converted to the declared type, or raise :class:`ParameterError`."""
        converted, problem = check_value(value, self)
        if problem is not None:
            raise ParameterError(
                f"parameter '{self.name}': expected {self.expected}, {problem}",
                parameter=self.name,
                expected=self.expected,
            )
        return converted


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
