"""The backend types: each backend package declares one, validation and ``flie-bt run`` both use it.

A backend package (``flie_bt/backends/<name>.py`` or ``flie_bt/backends/<name>/__init__.py``) declares a
module-level ``BACKEND = BackendType(name, schema, factory, check)``: what its ``backend:`` section (and
the mission's ``vehicle:``/``camera:`` sections) may hold, how to build the backend, and any check across
keys (a world file, box sizes). The mission loader and the CLI look a type up here by name, so a new
backend type is one new package and nothing else. Lookup imports the package on first use (a plugin
lookup by name, not an import of this package's), so nothing here depends on a backend, and a backend
whose dependencies are missing is reported, not fatal.

``type: package.module:factory`` names a factory outside the project: its keys are checked by the
factory itself.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flie_bt.config.errors import Mark, MissionError
from flie_bt.config.fields import Field, dataclass_fields

#: Keys every backend accepts: they drive the run loop, not the vehicle.
RUN_LOOP_FIELDS = (
    Field("type", str, doc="backend name (flie-bt behaviours lists them) or package.module:factory"),
    Field("tick_period", float, 0.05, "s", 1e-4, 10.0, doc="backend time that passes per tree tick"),
    Field("seed", int, 0, minimum=0, doc="random seed (noise, drift); --seed overrides it"),
    Field("max_time", float, 3600.0, "s", 0.0, None, doc="give up (mission failed) after this much time"),
)
RUN_LOOP_KEYS = tuple(f.name for f in RUN_LOOP_FIELDS)


@dataclass(frozen=True)
class BackendSchema:
    """The keys one backend type accepts: in ``backend:``, in nested sub-sections, in vehicle/camera.

    ``None`` for a part means "not checked here" (the backend checks it when it is built); ``backend``
    holds the type's own top-level keys (the run-loop keys are added by the loader). ``sections`` names
    the parameter dataclass a nested section fills: validation builds it, so the dataclass's own checks
    (``__post_init__``) fail at ``flie-bt validate``, not at take-off.
    """

    backend: tuple[Field, ...] | None
    nested: dict[str, tuple[Field, ...]] = field(default_factory=dict)
    vehicle: tuple[Field, ...] | None = None
    camera: tuple[Field, ...] | None = None
    note: str = ""
    sections: dict[str, type] = field(default_factory=dict)

    @classmethod
    def of(cls, backend: tuple[Field, ...], sections: dict[str, type], **parts: Any) -> BackendSchema:
        """A schema whose nested sections are the fields of the parameter dataclasses ``sections``."""
        nested = {name: dataclass_fields(section) for name, section in sections.items()}
        return cls(backend, nested, sections=dict(sections), **parts)


#: ``check(checked, raw, mark, base_dir, errors)``: the checked section, the section as written, its
#: mark, the mission file's directory; appends located errors.
Check = Callable[[dict[str, Any], Any, Mark, Path, list[MissionError]], None]


@dataclass(frozen=True)
class BackendType:
    """One backend type: its name, its keys (``schema()``, which may import optional dependencies), its
    factory (a flie_bt.mission_run.BackendConfig -> a Backend) and an optional check across keys."""

    name: str
    schema: Callable[[], BackendSchema]
    factory: Callable[[Any], Any]
    check: Check | None = None


_PACKAGE = "flie_bt.backends"
_DECLARES = re.compile(r"^BACKEND\s*[:=]", re.MULTILINE)
_registered: dict[str, BackendType] = {}


def _sources() -> dict[str, Path]:
    """The modules of the backends package, by name, and their source files (nothing imported)."""
    spec = importlib.util.find_spec(_PACKAGE)
    out: dict[str, Path] = {}
    folders = (spec.submodule_search_locations or ()) if spec is not None else ()
    for folder in folders:
        for entry in sorted(Path(folder).iterdir()):
            if entry.suffix == ".py" and not entry.name.startswith("_"):
                out[entry.stem] = entry
            elif (entry / "__init__.py").is_file():
                out[entry.name] = entry / "__init__.py"
    return out


def backend_names() -> tuple[str, ...]:
    """The backend types the project ships (their packages declare ``BACKEND``), plus any registered."""
    found = {name for name, src in _sources().items() if _DECLARES.search(src.read_text(encoding="utf-8"))}
    return tuple(sorted(found | set(_registered)))


def is_custom(kind: str) -> bool:
    """True for ``package.module:factory``, a factory outside the project."""
    module, _, factory = kind.partition(":")
    return bool(module.strip() and factory.strip())


def _custom(kind: str) -> BackendType:
    module, _, attr = kind.partition(":")

    def factory(config: Any) -> Any:
        return getattr(importlib.import_module(module), attr)(config)

    return BackendType(kind, lambda: BackendSchema(None), factory)


def register(backend: BackendType) -> None:
    """Make ``backend`` known by its name (the shipped ones are found without this; tests and plugins)."""
    _registered[backend.name] = backend


def backend_type(kind: str) -> BackendType | None:
    """The backend type ``kind`` (importing its package now), a custom factory's, or None for an unknown
    name. An import failure of a known backend propagates: the caller says why it is unavailable."""
    if kind in _registered:
        return _registered[kind]
    if is_custom(kind):
        return _custom(kind)
    if kind not in backend_names():
        return None
    return importlib.import_module(f"{_PACKAGE}.{kind}").BACKEND


def schema_or_note(kind: str) -> BackendSchema | None:
    """The keys of ``kind``; a schema with only a ``note`` when its package cannot be imported here
    (checked when the backend is built); None for an unknown name."""
    try:
        found = backend_type(kind)
        return found.schema() if found is not None else None
    except Exception as exc:  # not installed, or broken: the loader warns and checks what it can
        return BackendSchema(None, note=f"{type(exc).__name__}: {exc}")
