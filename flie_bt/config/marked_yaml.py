"""YAML with positions: every mapping and list remembers where each of its keys and items was written.

PyYAML throws its node marks away once it has built plain dicts, and silently keeps the last of two
duplicate keys. The mission loader needs both: an error must say ``line 12, column 7``, and a duplicated
``d_safety`` is a mistake, not a choice. :func:`load_yaml` returns :class:`MarkedDict` and
:class:`MarkedList` (ordinary ``dict`` and ``list`` subclasses) carrying those marks, built by a SafeLoader
subclass, so nothing executable can hide in a mission file.

Two more guards make a hostile or broken file an error instead of a hang or a crash: a document whose
aliases expand to more than :data:`MAX_NODES` nodes (a "billion laughs" anchor bomb) or that nests deeper
than :data:`MAX_DEPTH` is refused before it is built. And numbers in exponent form without a dot
(``1e-3``, ``2E6``), which YAML 1.1 (PyYAML) reads as strings, are read as numbers, as YAML 1.2 does.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from flie_bt.config.errors import Mark, MissionError

try:  # the C parser is ~10x faster and gives the same marks
    _Base = yaml.CSafeLoader  # type: ignore[attr-defined]
except AttributeError:  # pragma: no cover - depends on how PyYAML was built
    _Base = yaml.SafeLoader


class MarkedDict(dict):
    """A dict with the mark of the mapping itself, and of each key and each value."""

    mark: Mark
    key_marks: dict[Any, Mark]
    value_marks: dict[Any, Mark]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.mark = Mark("<unknown>", 0, 0)
        self.key_marks = {}
        self.value_marks = {}


class MarkedList(list):
    """A list with the mark of the sequence and of each item."""

    mark: Mark
    item_marks: list[Mark]

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.mark = Mark("<unknown>", 0, 0)
        self.item_marks = []


def plain(value: Any) -> Any:
    """MarkedDict/MarkedList -> dict/list, recursively (what a backend factory receives)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


#: Nodes a document may expand to once every alias is followed (the shipped mission has ~300).
MAX_NODES = 100_000
#: Nesting levels of mappings and lists (the shipped mission and library nest ~25 deep).
MAX_DEPTH = 100
#: Integers beyond this many bits (~1200 digits) are refused: Python cannot even print some of them.
MAX_INT_BITS = 4096


def _mark(file: str, yaml_mark: Any) -> Mark:
    return Mark(file, yaml_mark.line + 1, yaml_mark.column + 1)


class _MarkingLoader(_Base):  # type: ignore[misc, valid-type]
    """SafeLoader whose mappings and sequences keep their marks, and which records duplicate keys."""

    def __init__(self, stream: Any, file: str) -> None:
        super().__init__(stream)
        self.file = file
        self.duplicates: list[MissionError] = []

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        """PyYAML's, with a value it cannot convert (a 5000-digit integer, the 45th of month 13)
        reported at the value's mark instead of escaping as a bare ValueError."""
        try:
            data = super().construct_object(node, deep=deep)
            if isinstance(data, int) and data.bit_length() > MAX_INT_BITS:  # 0xfff... of any length
                raise OverflowError(f"an integer of more than {MAX_INT_BITS} bits")
            return data
        except yaml.MarkedYAMLError:
            raise
        except Exception as exc:
            shown = f"{node.value!r:.60}" if isinstance(node, yaml.ScalarNode) else f"tagged {node.tag}"
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read the value {shown}: {exc}", node.start_mark
            ) from None


def _construct_mapping(loader: _MarkingLoader, node: yaml.MappingNode) -> Any:
    data = MarkedDict()
    data.mark = _mark(loader.file, node.start_mark)
    yield data
    loader.flatten_mapping(node)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                "found an unhashable key",
                key_node.start_mark,
            ) from None
        value = loader.construct_object(value_node, deep=True)
        key_mark = _mark(loader.file, key_node.start_mark)
        if key in data:
            first = data.key_marks[key]
            loader.duplicates.append(
                MissionError(
                    f"duplicate key '{key}' (first written at line {first.line}, column {first.column})",
                    key_mark,
                    expected="each key once per mapping",
                )
            )
        data[key] = value
        data.key_marks[key] = key_mark
        data.value_marks[key] = _mark(loader.file, value_node.start_mark)


def _construct_sequence(loader: _MarkingLoader, node: yaml.SequenceNode) -> Any:
    data = MarkedList()
    data.mark = _mark(loader.file, node.start_mark)
    yield data
    for item in node.value:
        data.append(loader.construct_object(item, deep=True))
        data.item_marks.append(_mark(loader.file, item.start_mark))


_MarkingLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_MarkingLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)
# YAML 1.2 floats that YAML 1.1 leaves as strings: an exponent without a dot or without a sign.
_MarkingLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _children(node: Any) -> list[Any]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _too_big(root: Any) -> tuple[str, Any] | None:
    """Why the composed document ``root`` must not be built (alias bomb, recursion, nesting) and the
    first node found too big, or None.

    Sizes count a node once per place it appears (what building the document costs); nodes shared by
    aliases are measured once, so the check itself is linear in the text.
    """
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    expanding: set[int] = set()
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        kids = _children(node)
        if done:
            expanding.discard(key)
            size[key] = min(1 + sum(size[id(k)] for k in kids), MAX_NODES + 1)
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)
            if size[key] > MAX_NODES:
                return (
                    f"the document expands to more than {MAX_NODES} nodes once its aliases are "
                    "followed (an alias bomb?)",
                    node,
                )
            if depth[key] > MAX_DEPTH:
                return f"the document nests more than {MAX_DEPTH} levels deep", node
            continue
        if key in size:
            continue
        if key in expanding:
            return "an alias refers to a node that contains it (a recursive document)", node
        expanding.add(key)
        stack.append((node, True))
        stack.extend((k, False) for k in kids if id(k) not in size)
    return None


def load_yaml_text(text: str, file: str = "<string>") -> tuple[Any, list[MissionError]]:
    """Parse ``text``; returns (document, problems). A syntax error gives (None, [error at its mark])."""
    loader = _MarkingLoader(text, file)
    try:
        node = loader.get_single_node()
        too_big = _too_big(node) if node is not None else None
        if too_big is not None:
            problem, where = too_big
            limits = f"at most {MAX_NODES} nodes and {MAX_DEPTH} levels"
            return None, [MissionError(problem, _mark(file, where.start_mark), expected=limits)]
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        yaml_mark = exc.problem_mark or exc.context_mark
        mark = _mark(file, yaml_mark) if yaml_mark is not None else Mark(file, 1, 1)
        problem = exc.problem or "invalid YAML"
        context = f" {exc.context}" if exc.context else ""
        if (
            exc.context_mark is not None
            and exc.problem_mark is not None
            and exc.context_mark != exc.problem_mark
        ):
            context += f" (started at line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1})"
        return None, [MissionError(f"YAML syntax error: {problem}{context}", mark, expected="valid YAML")]
    except yaml.reader.ReaderError as exc:  # a control character or a bad byte: no mark, a position
        before = text[: exc.position]
        mark = Mark(file, before.count("\n") + 1, exc.position - (before.rfind("\n") + 1) + 1)
        ch = exc.character
        shown = f"U+{ch:04X}" if isinstance(ch, int) else repr(ch)
        return None, [
            MissionError(f"character {shown} is not allowed in YAML ({exc.reason})", mark, expected="text")
        ]
    except yaml.YAMLError as exc:  # pragma: no cover - other errors come with a mark
        return None, [MissionError(f"YAML error: {exc}", Mark(file, 1, 1), expected="valid YAML")]
    except RecursionError:  # pragma: no cover - MAX_DEPTH keeps construction shallow
        return None, [MissionError("the document nests too deeply", Mark(file, 1, 1), expected="valid YAML")]
    finally:
        loader.dispose()
    return data, loader.duplicates


def load_yaml(path: str | Path, display_name: str | None = None) -> tuple[Any, list[MissionError]]:
    """Read and parse a YAML file; ``display_name`` is how errors name it (defaults to ``path``)."""
    name = display_name if display_name is not None else str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:  # a directory, no permission, a name too long, ...
        reason = exc.strerror or type(exc).__name__
        return None, [MissionError(f"cannot read the file: {reason}", Mark(name, 1, 1), expected="a file")]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        return None, [
            MissionError(f"file is not UTF-8 text: {exc.reason}", Mark(name, line, column), expected="UTF-8")
        ]
    return load_yaml_text(text, name)
