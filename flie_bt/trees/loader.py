"""Load a mission file: sections, includes, subtrees and the tree, with every error located.

:func:`load_mission` returns a :class:`Mission` (the built py_trees root plus the checked backend,
vehicle, camera and parameter sections) or raises :class:`~flie_bt.config.errors.MissionErrors` listing
everything wrong with the file and the files it includes. :func:`check_mission` returns the errors
instead of raising. ``backend:`` is checked by its backend type (flie_bt.config.backends), looked up by
name; nothing here imports a backend.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import py_trees

from flie_bt.config import backends
from flie_bt.config.errors import Mark, MissionError, MissionErrors, display_path, suggest
from flie_bt.config.fields import Field, build, check_fields, dataclass_fields, key_mark, value_mark
from flie_bt.config.marked_yaml import MarkedDict, MarkedList, load_yaml, load_yaml_text, plain
from flie_bt.faults import FAULT_TYPES
from flie_bt.quiet import quiet_c_output
from flie_bt.safety import SafetyParams
from flie_bt.trees import schema
from flie_bt.trees.builder import TreeBuilder
from flie_bt.trees.composites import COMPOSITES
from flie_bt.trees.decorators import DECORATORS
from flie_bt.trees.registry import Registry, default_registry
from flie_bt.trees.scope import OverrideLayer, Scope, SubtreeDef, remap_layer
from flie_bt.trees.written import NodeErrors

LIBRARY_DIR = Path(__file__).parent / "library"


def library_names() -> list[str]:
    """Names of the subtree libraries shipped in the package (``include: [flie]``)."""
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.yaml"))


@dataclass
class Mission:
    """A loaded, checked mission: the tree's root and the sections a backend needs."""

    path: Path | None
    root: py_trees.behaviour.Behaviour
    version: int = schema.FORMAT_VERSION
    backend: dict[str, Any] = field(default_factory=dict)
    vehicle: dict[str, Any] = field(default_factory=dict)
    camera: dict[str, Any] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    faults: dict[str, Any] = field(default_factory=dict)  # checked; flie_bt.faults.faults_from_config
    safety: dict[str, Any] = field(default_factory=dict)  # checked; flie_bt.safety.SafetyParams fields
    subtrees: list[str] = field(default_factory=list)
    warnings: list[MissionError] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)  # the sections as written, with marks

    @property
    def base_dir(self) -> Path:
        """The directory relative paths in the file (world, includes) are resolved against."""
        return self.path.parent if self.path is not None else Path.cwd()

    def behaviour_tree(self) -> py_trees.trees.BehaviourTree:
        """A py_trees BehaviourTree around the root (call ``setup(backend=...)`` before ticking)."""
        return py_trees.trees.BehaviourTree(root=self.root)


def _existing_file(base: Path, name: str) -> tuple[Path | None, str]:
    """(resolved path, "") of an existing file ``name`` relative to ``base``, or (None or the path, why
    not). A name with a NUL byte, or too long for the file system, is "not found", not an exception."""
    try:
        target = (base / name).resolve()
    except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, symlink loop
        return None, f"not a usable path ({exc})"
    try:
        if target.is_file():
            return target, ""
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, EACCES
        return None, f"not a usable path ({exc.strerror if isinstance(exc, OSError) else exc})"
    return target, f"not found (looked for {display_path(target)})"


class _Loader:
    def __init__(self, registry: Registry) -> None:
        self.registry = registry
        self.errors: list[MissionError] = []
        self.warnings: list[MissionError] = []
        self.subtrees: dict[str, SubtreeDef] = {}
        self.loaded: set[Path] = set()
        self.include_layers: list[tuple[OverrideLayer, bool]] = []

    def error(
        self, message: str, mark: Mark, path: str, expected: str | None = None, suggestion: str | None = None
    ) -> None:
        self.errors.append(MissionError(message, mark, path, expected, suggestion))

    # ---------------------------------------------------------------------------------------- sections
    def check_fields(
        self,
        raw: Any,
        fields: tuple[Field, ...],
        path: str,
        mark: Mark,
        open_keys: bool = False,
        fill_defaults: bool = True,
        ignore: tuple[str, ...] = (),
    ) -> dict[str, Any]:
        """Check a section mapping against its fields (flie_bt.config.fields); the values, defaults
        filled when ``fill_defaults``."""
        return check_fields(
            raw,
            fields,
            path,
            mark,
            self.errors,
            open_keys=open_keys,
            fill_defaults=fill_defaults,
            ignore=ignore,
        )

    def check_backend(
        self, raw: Any, mark: Mark, base_dir: Path
    ) -> tuple[dict[str, Any], backends.BackendSchema | None]:
        """The checked ``backend:`` section (run-loop and top-level defaults filled) and its schema."""
        names = backends.backend_names()
        if raw is None:
            self.error(
                "missing 'backend' section",
                mark,
                "backend",
                "backend: {type: " + " | ".join(names) + ", ...}",
            )
            return {}, None
        if not isinstance(raw, dict):
            self.error(f"'backend' must be a mapping, got {raw!r}", mark, "backend", "backend: {type: ...}")
            return {}, None
        kind = raw.get("type")
        tmark = value_mark(raw, "type", mark)
        if not isinstance(kind, str) or not kind:
            self.error("missing backend 'type'", mark, "backend.type", "type: " + " | ".join(names))
            return {}, None
        with quiet_c_output():  # pybullet's C module prints its build time (to stderr) on import
            spec = backends.schema_or_note(kind)
        if spec is None:
            self.error(
                f"unknown backend type '{kind}'",
                tmark,
                "backend.type",
                expected="one of " + ", ".join(names) + ", or package.module:factory",
                suggestion=suggest(kind, names),
            )
            return {}, None
        if spec.note:
            self.warnings.append(
                MissionError(
                    f"backend '{kind}' cannot be imported here ({spec.note}); its options are checked "
                    "when it is built",
                    tmark,
                    "backend.type",
                )
            )
        if spec.backend is None:
            out = self.check_fields(raw, backends.RUN_LOOP_FIELDS, "backend", mark, open_keys=True)
        else:
            top = (*backends.RUN_LOOP_FIELDS, *(f for f in spec.backend if f.name not in spec.nested))
            out = self.check_fields(raw, top, "backend", mark, ignore=tuple(spec.nested))
            for name, fields in spec.nested.items():
                if name in raw:
                    nmark, found = value_mark(raw, name, mark), len(self.errors)
                    out[name] = self.check_fields(
                        raw[name], fields, f"backend.{name}", nmark, fill_defaults=False
                    )
                    if name in spec.sections and len(self.errors) == found:  # its own checks, too
                        build(spec.sections[name], raw[name], f"backend.{name}", nmark, self.errors)
        world = out.get("world")
        if isinstance(world, str):
            _, why = _existing_file(base_dir, world)
            if why:
                self.error(
                    f"world file {world!r:.200} {why}",
                    value_mark(raw, "world", mark),
                    "backend.world",
                    expected="an existing world file, relative to the mission file",
                )
                return out, spec
        kind_type = backends.backend_type(kind) if spec.backend is not None else None
        if kind_type is not None and kind_type.check is not None:
            kind_type.check(out, raw, mark, base_dir, self.errors)
        return out, spec

    def check_faults(self, raw: Any, mark: Mark) -> dict[str, Any]:
        """The checked ``faults:`` section: ``{name: {field: value}}`` (defaults not filled), plus an
        optional base ``seed``. Each fault is off unless listed; an unknown name gets a did-you-mean."""
        if raw is None:
            return {}
        if not isinstance(raw, dict):
            self.error(
                f"'faults' must be a mapping of fault names, got {raw!r}",
                mark,
                "faults",
                "faults: {depth_dropout: {fraction: 0.05}, ...}",
            )
            return {}
        names = list(FAULT_TYPES)
        out: dict[str, Any] = {}
        for name, values in raw.items():
            kmark, vmark = key_mark(raw, name, mark), value_mark(raw, name, mark)
            if name == "seed":
                if isinstance(values, bool) or not isinstance(values, int) or values < 0:
                    self.error(f"bad fault seed {values!r}", vmark, "faults.seed", "an integer >= 0")
                else:
                    out["seed"] = values
                continue
            cls = FAULT_TYPES.get(name) if isinstance(name, str) else None
            if cls is None:
                self.error(
                    f"unknown fault '{name}'",
                    kmark,
                    f"faults.{name}",
                    expected="one of " + ", ".join(names) + " (or seed)",
                    suggestion=suggest(str(name), [*names, "seed"]),
                )
                continue
            fields = dataclass_fields(cls)
            out[name] = self.check_fields(values, fields, f"faults.{name}", vmark, fill_defaults=False)
        return out

    def check_safety(self, raw: Any, mark: Mark) -> dict[str, Any]:
        """The checked ``safety:`` section (defaults not filled): the rules of flie_bt.safety (the runner's,
        the seen-space layer's and a link's)."""
        if raw is None:
            return {}
        out = self.check_fields(raw, schema.SAFETY_FIELDS, "safety", mark, fill_defaults=False)
        try:
            SafetyParams(**out)
        except (TypeError, ValueError) as exc:  # the corners: both or neither, min below max
            self.error(str(exc), mark, "safety", "geofence_min and geofence_max, min < max on x, y and z")
            return {}
        return out

    # ---------------------------------------------------------------------------------------- includes
    def resolve_include(self, item: Any, mark: Mark, path: str, base_dir: Path) -> tuple[Path, bool] | None:
        """(file, is_library) of one include item, or None (error recorded)."""
        name = item
        if isinstance(item, dict):
            keys = [k for k in ("library", "file") if k in item]
            if len(keys) != 1:
                self.error(
                    "an include mapping names one 'library' or one 'file'",
                    mark,
                    path,
                    expected="{library: flie} or {file: other.yaml}, with optional parameters and remap",
                )
                return None
            for key in item:
                if key not in ("library", "file", "parameters", "remap"):
                    self.error(
                        f"unknown key '{key}' in include",
                        key_mark(item, key, mark),
                        f"{path}.{key}",
                        expected="library or file, parameters, remap",
                        suggestion=suggest(str(key), ["library", "file", "parameters", "remap"]),
                    )
            name = item[keys[0]]
            mark = value_mark(item, keys[0], mark)
            if keys[0] == "library":
                return self._library(name, mark, path)
            if not isinstance(name, str):
                self.error(f"bad include file {name!r}", mark, f"{path}.file", "a path")
                return None
            return self._file(name, mark, path, base_dir)
        if not isinstance(name, str) or not name:
            self.error(f"bad include {name!r}", mark, path, "a library name (flie) or a file path")
            return None
        if "/" not in name and not name.endswith((".yaml", ".yml")):
            return self._library(name, mark, path)
        return self._file(name, mark, path, base_dir)

    def _library(self, name: Any, mark: Mark, path: str) -> tuple[Path, bool] | None:
        names = library_names()
        if name not in names:
            self.error(
                f"unknown subtree library {name!r}",
                mark,
                path,
                expected="one of " + ", ".join(names) + " (or a file path ending in .yaml)",
                suggestion=suggest(str(name), names),
            )
            return None
        return LIBRARY_DIR / f"{name}.yaml", True

    def _file(self, name: str, mark: Mark, path: str, base_dir: Path) -> tuple[Path, bool] | None:
        target, why = _existing_file(base_dir, name)
        if why or target is None:
            self.error(
                f"included file {name!r:.200} {why}",
                mark,
                path,
                expected="an existing file, relative to the including file",
            )
            return None
        return target, False

    def load_file(
        self,
        file: Path,
        data: Any,
        stack: tuple[Path, ...],
        params: tuple[OverrideLayer, ...],
        remaps: tuple[OverrideLayer, ...],
        library: bool,
        is_mission: bool,
    ) -> None:
        """Check a file's sections, follow its includes, register its subtrees."""
        name = display_path(file)
        top = Mark(name, 1, 1)
        if data is None:
            data = MarkedDict()
            data.mark = top
        if not isinstance(data, dict):
            self.error(
                "a mission file is a mapping of sections",
                getattr(data, "mark", top),
                "",
                "version, backend, tree, ...",
            )
            return
        allowed = schema.MISSION_SECTIONS if is_mission else schema.INCLUDE_SECTIONS
        for key in data:
            if key not in allowed:
                extra = (
                    ""
                    if is_mission or key not in schema.MISSION_SECTIONS
                    else " (an included file only provides subtrees)"
                )
                self.error(
                    f"unknown section '{key}'{extra}",
                    key_mark(data, key, top),
                    str(key),
                    expected="one of " + ", ".join(allowed),
                    suggestion=suggest(str(key), allowed),
                )
        version = data.get("version", schema.FORMAT_VERSION)
        if version != schema.FORMAT_VERSION or isinstance(version, bool):
            self.error(
                f"unsupported format version {version!r}",
                value_mark(data, "version", top),
                "version",
                expected=str(schema.FORMAT_VERSION),
            )
        includes = data.get("include", [])
        imark = value_mark(data, "include", top)
        if isinstance(includes, str | dict):
            includes = MarkedList([includes])
            includes.item_marks = [imark]
        if not isinstance(includes, list):
            self.error(
                f"'include' must be a list, got {includes!r}", imark, "include", "include: [flie, other.yaml]"
            )
            includes = []
        for i, item in enumerate(includes):
            ipath = f"include[{i}]"
            mark = (
                includes.item_marks[i]
                if hasattr(includes, "item_marks") and i < len(includes.item_marks)
                else imark
            )
            resolved = self.resolve_include(item, mark, ipath, file.parent)
            if resolved is None:
                continue
            target, is_lib = resolved
            if target in stack:
                chain = " -> ".join(display_path(p) for p in (*stack[stack.index(target) :], target))
                self.error(
                    f"include cycle: {chain}", mark, ipath, expected="includes that do not include back"
                )
                continue
            if target in self.loaded:
                if isinstance(item, dict) and ("parameters" in item or "remap" in item):
                    self.error(
                        f"{display_path(target)} is already included: these overrides would be ignored",
                        mark,
                        ipath,
                        expected="one include of each file, carrying its overrides",
                    )
                continue
            self.loaded.add(target)
            sub_params, sub_remaps = params, remaps
            if isinstance(item, dict):
                label = f"include {display_path(target)}"
                if "parameters" in item:
                    values = item["parameters"]
                    if isinstance(values, MarkedDict):
                        layer = OverrideLayer(values, f"{ipath}.parameters", label)
                        self.include_layers.append((layer, False))
                        sub_params = (*params, layer)
                    else:
                        self.error(
                            "include 'parameters' must be a mapping",
                            value_mark(item, "parameters", mark),
                            f"{ipath}.parameters",
                            "a mapping",
                        )
                if "remap" in item:
                    rl = remap_layer(NodeErrors(self.errors), item, ipath, mark, label)
                    if rl is not None:
                        self.include_layers.append((rl, True))
                        sub_remaps = (*remaps, rl)
            sub_data, problems = load_yaml(target, display_path(target))
            self.errors.extend(problems)
            if sub_data is None and problems:
                continue
            self.load_file(
                target, sub_data, (*stack, target), sub_params, sub_remaps, library or is_lib, False
            )
        self.register_subtrees(data, top, params, remaps, library)

    def register_subtrees(
        self,
        data: Mapping[str, Any],
        top: Mark,
        params: tuple[OverrideLayer, ...],
        remaps: tuple[OverrideLayer, ...],
        library: bool,
    ) -> None:
        raw = data.get("subtrees")
        if raw is None:
            return
        smark = value_mark(data, "subtrees", top)
        if not isinstance(raw, dict):
            self.error(
                f"'subtrees' must be a mapping of name: node, got {raw!r}", smark, "subtrees", "a mapping"
            )
            return
        reserved = {*COMPOSITES, *DECORATORS, "subtree"}
        for name, body in raw.items():
            kmark = key_mark(raw, name, smark)
            path = f"subtrees.{name}"
            if not isinstance(name, str) or name in reserved:
                self.error(
                    f"{name!r} cannot name a subtree",
                    kmark,
                    path,
                    "a name that is not a composite or decorator",
                )
                continue
            if name in self.registry:
                self.error(
                    f"subtree '{name}' has the name of a behaviour", kmark, path, "a name no behaviour has"
                )
                continue
            if name in self.subtrees:
                first = self.subtrees[name].defined_at or self.subtrees[name].mark
                self.error(
                    f"subtree '{name}' is defined twice (first at {first})",
                    kmark,
                    path,
                    "unique subtree names",
                )
                continue
            doc = ""
            node = body
            node_mark = value_mark(raw, name, smark)
            if isinstance(body, dict) and "tree" in body:
                for key in body:
                    if key not in ("tree", "doc"):
                        self.error(
                            f"unknown key '{key}' in subtree '{name}'",
                            key_mark(body, key, node_mark),
                            f"{path}.{key}",
                            "tree, doc",
                            suggest(str(key), ["tree", "doc"]),
                        )
                doc = str(body.get("doc", ""))
                node = body["tree"]
                node_mark = value_mark(body, "tree", node_mark)
                path = f"{path}.tree"
            self.subtrees[name] = SubtreeDef(
                name, node, node_mark, path, doc, params, remaps, library, defined_at=kmark
            )


CAMERA_PARAMETERS = ("hfov_deg", "vfov_deg")


def _camera_layer(data: Any) -> OverrideLayer | None:
    """The camera section's field of view as parameters (below the mission's): the planner's α and β
    should be the camera's, so a mission that sets the camera need not repeat them."""
    camera = data.get("camera") if isinstance(data, dict) else None
    if not isinstance(camera, MarkedDict):
        return None
    values = MarkedDict({k: camera[k] for k in CAMERA_PARAMETERS if k in camera})
    if not values:
        return None
    values.mark = camera.mark
    values.key_marks = {k: camera.key_marks[k] for k in values}
    values.value_marks = {k: camera.value_marks[k] for k in values}
    return OverrideLayer(values, "camera", "the camera section")


def _load(
    data: Any, problems: list[MissionError], file: Path | None, display: str, registry: Registry | None
) -> tuple[Mission | None, list[MissionError], list[MissionError]]:
    """Check a parsed document; a bug in the checks is still reported as a located error, not a
    traceback (tests/test_fuzz_missions.py makes sure it never has to)."""
    try:
        return _check_and_build(data, problems, file, display, registry)
    except Exception as exc:
        bug = MissionError(
            f"internal error while checking this file ({type(exc).__name__}: {exc}); please report it "
            "with the file",
            Mark(display, 1, 1),
        )
        return None, [*problems, bug], []


def _check_and_build(
    data: Any, problems: list[MissionError], file: Path | None, display: str, registry: Registry | None
) -> tuple[Mission | None, list[MissionError], list[MissionError]]:
    """Check every section (includes and subtrees too) and build the tree: (mission or None, errors,
    warnings)."""
    registry = registry if registry is not None else default_registry()
    loader = _Loader(registry)
    loader.errors.extend(problems)
    if data is None and problems:
        return None, loader.errors, []
    top = Mark(display, 1, 1)
    if data is None:  # an empty file (or only comments): report the missing sections
        data = MarkedDict()
        data.mark = top
    base = file.parent if file is not None else Path.cwd()
    key = file if file is not None else Path(display)
    loader.loaded.add(key)
    loader.load_file(key, data, (key,), (), (), False, True)
    if not isinstance(data, dict):
        return None, loader.errors, []
    backend, spec = loader.check_backend(data.get("backend"), value_mark(data, "backend", top), base)
    sections: dict[str, dict[str, Any]] = {}
    for section in ("vehicle", "camera"):
        fields = getattr(spec, section) if spec is not None else None
        smark = value_mark(data, section, top)
        if section in data and spec is not None and section in spec.nested and section in backend:
            loader.error(
                f"'{section}' is given both at the top level and in the backend section",
                key_mark(data, section, top),
                section,
                expected=f"one '{section}' section",
            )
        if fields is None:
            raw_section = data.get(section)
            if raw_section is not None and not isinstance(raw_section, dict):
                loader.error(
                    f"'{section}' must be a mapping, got {raw_section!r}", smark, section, "a mapping"
                )
            sections[section] = plain(raw_section) if isinstance(raw_section, dict) else {}
        else:
            sections[section] = loader.check_fields(
                data.get(section), fields, section, smark, fill_defaults=False
            )
    vehicle, camera = sections["vehicle"], sections["camera"]
    faults = loader.check_faults(data.get("faults"), value_mark(data, "faults", top))
    safety = loader.check_safety(data.get("safety"), value_mark(data, "safety", top))
    raw_backend = data.get("backend")
    legacy = raw_backend.get("safety") if isinstance(raw_backend, dict) else None
    for key in sorted(set(legacy) & set(safety)) if isinstance(legacy, dict) else ():
        loader.error(
            f"'{key}' is set both in the mission's safety: section and in backend.safety",
            key_mark(legacy, key, top),
            f"backend.safety.{key}",
            expected="one place: the mission's safety: section",
        )

    mission_params = data.get("parameters")
    pmark = value_mark(data, "parameters", top)
    layer = None
    if mission_params is not None:
        if isinstance(mission_params, MarkedDict):
            layer = OverrideLayer(mission_params, "parameters", "the mission's parameters")
        else:
            loader.error(
                f"'parameters' must be a mapping, got {mission_params!r}", pmark, "parameters", "name: value"
            )
    builder = TreeBuilder(registry, loader.subtrees, layer, _camera_layer(data), errors=loader.errors)
    root = None
    if "tree" not in data:
        loader.error("missing 'tree' section", top, "tree", "tree: <the root node>")
    else:
        root = builder.build(data["tree"], "tree", value_mark(data, "tree", top), Scope(), default_name=None)
    # Subtrees of this file that the tree does not use are still checked (a caller may supply required
    # parameters, so those are not demanded).
    for definition in list(loader.subtrees.values()):
        if not definition.used and not definition.library:
            builder.build(
                definition.body,
                definition.path,
                definition.mark,
                Scope(stack=(definition.name,), lenient=True),
                default_name=definition.name,
            )
    all_names = registry.all_parameter_names()
    if layer is not None:
        builder.report_unused_keys(layer, "this mission", remap=False, fallback=all_names)
    for inc_layer, is_remap in loader.include_layers:
        builder.report_unused_keys(inc_layer, inc_layer.label, remap=is_remap, fallback=None)
    errors = sorted(loader.errors, key=lambda e: (e.file or "", e.line or 0, e.column or 0))
    if errors or root is None:
        return None, errors, loader.warnings
    mission = Mission(
        path=file,
        root=root,
        version=int(data.get("version", schema.FORMAT_VERSION)),
        backend=backend,
        vehicle=vehicle,
        camera=camera,
        parameters=plain(mission_params) if isinstance(mission_params, dict) else {},
        faults=faults,
        safety=safety,
        subtrees=sorted(loader.subtrees),
        warnings=loader.warnings,
        raw={k: data.get(k) for k in ("backend", "vehicle", "camera") if k in data},
    )
    return mission, [], loader.warnings


def check_mission(
    path: str | Path, registry: Registry | None = None
) -> tuple[Mission | None, list[MissionError], list[MissionError]]:
    """(mission or None, errors, warnings) for a mission file; never raises for a bad file."""
    file = Path(path)
    try:
        exists = file.is_file()
        display = display_path(file.resolve()) if exists else str(path)
    except (OSError, ValueError) as exc:
        display = str(path)
        reason = exc.strerror if isinstance(exc, OSError) else str(exc)
        message = f"mission file '{path!s:.200}' cannot be used: {reason}"
        return None, [MissionError(message, Mark(f"{display:.200}", 1, 1), "", "an existing file")], []
    if not exists:
        return (
            None,
            [MissionError(f"mission file '{path}' not found", Mark(str(path), 1, 1), "", "an existing file")],
            [],
        )
    data, problems = load_yaml(file, display)
    return _load(data, problems, file.resolve(), display, registry)


def check_faults_section(
    raw: Any, mark: Mark, path: str = "faults"
) -> tuple[dict[str, Any], list[MissionError]]:
    """A ``faults:`` section checked as a mission's is (for campaign files): (checked, errors), the
    errors' key paths starting at ``path``."""
    loader = _Loader(default_registry())
    checked = loader.check_faults(raw, mark)
    for error in loader.errors:
        if path != "faults" and error.path.startswith("faults"):
            error.path = path + error.path[len("faults") :]
    return checked, loader.errors


def load_mission(path: str | Path, registry: Registry | None = None) -> Mission:
    """Load and check a mission file; raises MissionErrors with every problem found."""
    mission, errors, _ = check_mission(path, registry)
    if errors or mission is None:
        raise MissionErrors(errors)
    return mission


def load_mission_text(
    text: str, file: str = "<string>", registry: Registry | None = None, base_dir: str | Path | None = None
) -> Mission:
    """Load a mission from a string (tests, notebooks); includes resolve against ``base_dir``."""
    data, problems = load_yaml_text(text, file)
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    mission, errors, _ = _load(
        data, problems, (base / file).resolve() if base_dir is not None else None, file, registry
    )
    if errors or mission is None:
        raise MissionErrors(errors)
    return mission
