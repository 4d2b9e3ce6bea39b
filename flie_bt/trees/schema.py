"""The mission file's sections and the value checks shared by sections and behaviour parameters.

A mission file has these top-level sections (all optional except ``tree`` in a mission; an included file
holds only ``version``, ``include`` and ``subtrees``):

``version``     the format version, 1
``backend``     which backend runs the mission (``type``) and its options
``vehicle``     the airframe the backend simulates or drives
``camera``      the depth+RGB camera (D455 defaults)
``parameters``  mission-wide behaviour parameters, inherited by every behaviour that declares them
``faults``      fault injection (flie_bt.faults): each listed fault's parameters, checked here
``safety``      the runner's geofence and controller watchdog (flie_bt.safety.SafetyParams)
``include``     library subtrees (``flie``) or other files providing subtrees
``subtrees``    named subtrees this file defines
``tree``        the root node

Sections other than ``tree``/``subtrees``/``include``/``parameters`` are checked *structurally* here: the
keys, types, units and ranges, without importing a backend, so ``flie-bt validate`` works on a machine
where the simulator is missing. Values are checked by :func:`check_value`, which also checks behaviour
parameters (anything with ``type``, ``minimum``, ``maximum``, ``choices`` and ``unit`` attributes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from flie_bt.quiet import quiet_c_output
from flie_bt.ros2.params import Ros2BackendParams, Ros2Params
from flie_bt.safety import SafetyParams

FORMAT_VERSION = 1

MISSION_SECTIONS = (
    "version",
    "backend",
    "vehicle",
    "camera",
    "parameters",
    "faults",
    "safety",
    "include",
    "subtrees",
    "tree",
)
INCLUDE_SECTIONS = ("version", "include", "subtrees")

_NO_DEFAULT = object()


@dataclass(frozen=True)
class Field:
    """One key of a section: its type, unit, range and meaning."""

    name: str
    type: Any
    default: Any = _NO_DEFAULT
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None
    doc: str = ""
    length: int | None = None  # for list fields: the number of numbers (e.g. 3 for a position)
    nullable: bool = False  # null (None) is a valid value: "not set"

    @property
    def required(self) -> bool:
        """True when the key must be given."""
        return self.default is _NO_DEFAULT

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


# Keys every backend accepts (they drive the run loop, not the vehicle).
BACKEND_COMMON = (
    Field("type", str, doc="backend name: scripted, pybullet, or package.module:factory"),
    Field("tick_period", float, 0.05, "s", 1e-4, 10.0, doc="backend time that passes per tree tick"),
    Field("seed", int, 0, minimum=0, doc="random seed (noise, drift); --seed overrides it"),
    Field("max_time", float, 3600.0, "s", 0.0, None, doc="give up (mission failed) after this much time"),
)

BOX_FIELDS = (
    Field("center", list, unit="m", length=3, doc="box centre, world"),
    Field("size", list, unit="m", length=3, doc="full extents along the box's axes"),
    Field("yaw", float, 0.0, "rad", -2 * math.pi, 2 * math.pi),
    Field("texture", int, 0, minimum=0, doc="seed of the face colours"),
)


@dataclass(frozen=True)
class BackendSchema:
    """The keys one backend type accepts: in ``backend:``, in nested sub-sections, in vehicle/camera.

    ``None`` for a part means "not checked here" (the backend checks it when it is built).
    """

    backend: tuple[Field, ...] | None
    nested: dict[str, tuple[Field, ...]]
    vehicle: tuple[Field, ...] | None
    camera: tuple[Field, ...] | None
    note: str = ""


SCRIPTED = BackendSchema(
    backend=(
        *BACKEND_COMMON,
        Field(
            "boxes", list, [], doc="the world: [{center: [x,y,z], size: [sx,sy,sz], yaw: rad, texture: int}]"
        ),
        Field("ground", bool, True, doc="the camera sees the ground plane z = 0"),
        Field("start_position", list, [0.0, 0.0, 0.0], "m", length=3),
        Field("start_yaw", float, 0.0, "rad", -math.pi, math.pi),
        Field(
            "flying", bool, False, doc="start hovering at start_position instead of disarmed on the ground"
        ),
        Field("climb_speed", float, 0.5, "m/s", 0.01, 20.0),
        Field("step", float, 0.05, "s", 1e-4, 1.0, doc="integration step of advance()"),
        Field("drift", list, [0.0, 0.0, 0.0], "m/s", length=3, doc="drift of the estimated position"),
    ),
    nested={},
    vehicle=(
        Field("max_speed", float, 1.0, "m/s", 0.01, 50.0),
        Field("max_yaw_rate", float, 1.0, "rad/s", 0.01, 20.0),
        Field("radius", float, 0.15, "m", 0.01, 5.0, doc="closer than this to a box is a crash"),
    ),
    camera=(
        Field("width", int, 160, "px", 1, 4000),
        Field("height", int, 100, "px", 1, 4000),
        Field("hfov_deg", float, 86.0, "deg", 1.0, 179.0),
        Field("vfov_deg", float, 57.0, "deg", 1.0, 179.0),
        Field("min_depth", float, 0.4, "m", 0.0, 100.0, doc="nearer returns are invalid"),
        Field("far", float, 10.0, "m", 0.01, 1000.0, doc="farther returns are invalid"),
        Field("noise", float, 0.0, "1/m", 0.0, 1.0, doc="depth noise sigma = noise * Z^2"),
    ),
)

KNOWN_BACKENDS = ("scripted", "pybullet", "mavlink", "ros2")


def dataclass_fields(cls: type) -> tuple[Field, ...]:
    """Fields of a parameter dataclass (numbers, bools, strings, fixed-length tuples of numbers).

    A field's ``metadata`` may declare ``unit``, ``minimum``, ``maximum``, ``doc`` and ``choices``;
    they are checked like a behaviour parameter's (flie_bt.faults declares them).
    """
    import dataclasses
    import types
    import typing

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
            default = _NO_DEFAULT
        meta = {k: f.metadata[k] for k in ("unit", "minimum", "maximum", "doc", "choices") if k in f.metadata}
        meta = {k: v for k, v in meta.items() if v is not None}  # declared bounds, units, choices
        meta["nullable"] = nullable
        if hint in (float, int, bool, str):
            out.append(Field(f.name, hint, default, **meta))
        elif origin is tuple and args and Ellipsis not in args:
            out.append(Field(f.name, list, default, length=len(args), **meta))
        else:
            out.append(Field(f.name, object, default, **meta))
    return tuple(out)


SCRIPTED.nested["ros2"] = dataclass_fields(Ros2Params)  # mission out on ROS 2 (flie_bt.ros2.hook)


#: The ``safety:`` section's keys, read from the runner's parameter class so they cannot drift.
SAFETY_FIELDS = dataclass_fields(SafetyParams)


def backend_schema(kind: str) -> BackendSchema | None:
    """The schema of backend ``kind``; None for an unknown name.

    The PyBullet backend's keys are read from its parameter dataclasses (``flie_bt.backends.pybullet``:
    ``SimulationParams`` and ``SECTIONS``), so they cannot drift from the code; when that package cannot
    be imported the section is accepted as written and checked when the backend is built.
    """
    if kind == "scripted":
        return SCRIPTED
    if kind == "pybullet":
        try:
            with quiet_c_output():  # pybullet's C module prints its build time (to stderr) on import
                import flie_bt.backends.pybullet as pb
            sim = dataclass_fields(pb.SimulationParams)
            nested = {name: dataclass_fields(cls) for name, cls in pb.SECTIONS.items()}
        except Exception as exc:  # not installed, or broken: check what we can
            return BackendSchema(None, {}, None, None, note=f"{type(exc).__name__}: {exc}")
        top = (*BACKEND_COMMON, Field("world", str, doc="world file, relative to the mission file"), *sim)
        return BackendSchema(top, nested, nested.get("vehicle"), nested.get("camera"))
    if kind == "mavlink":
        try:
            import flie_bt.backends.mavlink as mv

            top = dataclass_fields(mv.MavlinkParams)  # needs pymavlink (the `vehicle` extra)
            nested = {name: dataclass_fields(cls) for name, cls in mv.SECTIONS.items()}
        except Exception as exc:  # not installed: check what we can, the backend checks the rest
            return BackendSchema(None, {}, None, None, note=f"{type(exc).__name__}: {exc}")
        return BackendSchema((*BACKEND_COMMON, *top), nested, None, None)
    if kind == "ros2":  # sensors in, setpoints out (flie_bt.ros2.backend); pure dataclasses, no rclpy
        top = dataclass_fields(Ros2BackendParams)
        return BackendSchema((*BACKEND_COMMON, *top), {"ros2": dataclass_fields(Ros2Params)}, None, None)
    module, _, factory = kind.partition(":")
    if module.strip() and factory.strip():  # package.module:factory, checked when it is built
        return BackendSchema(None, {}, None, None)
    return None


def _type_name(t: Any) -> str:
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string", list: "a list"}
    if t in names:
        return names[t]
    if t is tuple:
        return "a list"
    if t is dict:
        return "a mapping"
    if t is object or t is Any:
        return "any value"
    return f"a {getattr(t, '__name__', str(t))}"


def describe(spec: Any) -> str:
    """What a valid value looks like: ``a number in [0.1, 5] m``."""
    choices = getattr(spec, "choices", None)
    if choices:
        return "one of " + ", ".join(repr(c) for c in choices)
    text = _type_name(getattr(spec, "type", object))
    length = getattr(spec, "length", None)
    if length:
        text = f"a list of {length} numbers"
    lo, hi = getattr(spec, "minimum", None), getattr(spec, "maximum", None)
    if lo is not None and hi is not None:
        text += f" in [{lo:g}, {hi:g}]"
    elif lo is not None:
        text += f" >= {lo:g}"
    elif hi is not None:
        text += f" <= {hi:g}"
    unit = getattr(spec, "unit", "")
    if unit:
        text += f" {unit}"
    if getattr(spec, "nullable", False):
        text += " (or null)"
    return text


def _as_number(value: Any) -> float | None:
    """A YAML number (PyYAML reads ``1e-3`` as a string, so accept numeric strings too)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return value
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _finite(value: Any) -> float | None:
    """``value`` as a finite float, or None."""
    num = _as_number(value)
    if num is None:
        return None
    try:
        num = float(num)
    except OverflowError:
        return None
    return num if math.isfinite(num) else None


def check_value(value: Any, spec: Any) -> tuple[Any, str | None]:
    """Check ``value`` against ``spec``; returns (the value, converted), None) or (value, problem)."""
    t = getattr(spec, "type", object)
    if value is None and getattr(spec, "nullable", False):
        return value, None
    problem = f"got {value!r}"
    if t is float:
        num = _as_number(value)
        if num is None:
            return value, problem
        try:
            value = float(num)
        except OverflowError:
            return value, f"{problem} (too large)"
        if not math.isfinite(value):
            return value, f"got {value!r} (not finite)"
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return value, problem
    elif t is bool:
        if not isinstance(value, bool):
            return value, problem
    elif t is str:
        if not isinstance(value, str):
            return value, problem
    elif t in (list, tuple):
        if not isinstance(value, list | tuple):
            return value, problem
        length = getattr(spec, "length", None)
        if length is not None:
            nums = [_finite(v) for v in value]
            if len(value) != length or any(n is None for n in nums):
                return value, f"{problem} (needs {length} finite numbers)"
            value = nums
        value = tuple(value) if t is tuple else list(value)
    elif t is dict:
        if not isinstance(value, Mapping):
            return value, problem
    elif t is object or t is Any:
        pass
    elif isinstance(t, type) and not isinstance(value, t):
        try:
            value = t(value)  # e.g. an enum from its value
        except Exception:
            return value, problem
    choices = getattr(spec, "choices", None)
    if choices and value not in choices:
        return value, problem
    lo, hi = getattr(spec, "minimum", None), getattr(spec, "maximum", None)
    numeric = isinstance(value, int | float) and not isinstance(value, bool)
    if numeric and ((lo is not None and value < lo) or (hi is not None and value > hi)):
        return value, f"got {value!r} (out of range)"
    return value, None
