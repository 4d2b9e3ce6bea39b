"""YAML with positions: every mapping and list remembers where each of its keys and items was written.

PyYAML throws its node marks away once it has built plain dicts, and silently keeps the last of two
duplicate keys. The mission loader needs both: an error must say ``line 12, column 7``, and a duplicated
``d_safety`` is a mistake, not a choice. :func:`load_yaml` returns :class:`MarkedDict` and
:class:`MarkedList` (ordinary ``dict`` and ``list`` subclasses) carrying those marks, built by a SafeLoader
subclass, so nothing executable can hide in a mission file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from flie_bt.trees.errors import Mark, MissionError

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


def _mark(file: str, yaml_mark: Any) -> Mark:
    return Mark(file, yaml_mark.line + 1, yaml_mark.column + 1)


class _MarkingLoader(_Base):  # type: ignore[misc, valid-type]
    """SafeLoader whose mappings and sequences keep their marks, and which records duplicate keys."""

    def __init__(self, stream: Any, file: str) -> None:
        super().__init__(stream)
        self.file = file
        self.duplicates: list[MissionError] = []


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


def load_yaml_text(text: str, file: str = "<string>") -> tuple[Any, list[MissionError]]:
    """Parse ``text``; returns (document, problems). A syntax error gives (None, [error at its mark])."""
    loader = _MarkingLoader(text, file)
    try:
        data = loader.get_single_data()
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
    except yaml.YAMLError as exc:  # pragma: no cover - reader errors (bad encoding) without a mark
        return None, [MissionError(f"YAML error: {exc}", Mark(file, 1, 1), expected="valid YAML")]
    finally:
        loader.dispose()
    return data, loader.duplicates


def load_yaml(path: str | Path, display_name: str | None = None) -> tuple[Any, list[MissionError]]:
    """Read and parse a YAML file; ``display_name`` is how errors name it (defaults to ``path``)."""
    name = display_name if display_name is not None else str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        return None, [MissionError(f"file is not UTF-8 text: {exc.reason}", Mark(name, 1, 1))]
    return load_yaml_text(text, name)
