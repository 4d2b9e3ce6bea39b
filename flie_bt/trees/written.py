"""A node as the mission file writes it, and the located errors found reading it.

Every part of the tree builder (the composites and decorators tables, subtree calls, behaviours) reads
attributes through :class:`NodeErrors`, so one run reports a file's errors together and each once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flie_bt.config.errors import Mark, MissionError, suggest
from flie_bt.config.fields import key_mark, value_mark
from flie_bt.config.marked_yaml import MarkedDict


def loose_spelling(word: str) -> str:
    """``success_on_all``, ``SuccessOnAll`` and ``success-on-all`` alike: a policy may be spelt any way."""
    return word.replace("_", "").replace("-", "").lower()


@dataclass(frozen=True)
class WrittenNode:
    """One node as written: its type name, its attributes (a mapping), its key path and position."""

    type_name: str
    body: MarkedDict
    path: str
    mark: Mark


class NodeErrors:
    """The errors of one build, each recorded once (a node reached through two subtree calls is read
    twice), with the checks every kind of node makes of its attributes."""

    def __init__(self, errors: list[MissionError] | None = None) -> None:
        self.errors: list[MissionError] = errors if errors is not None else []
        self._seen: set[str] = set()
        self._inherited: set[tuple[Mark, str]] = set()

    def error(
        self,
        message: str,
        mark: Mark,
        path: str,
        expected: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        """Record one error (the same error reached twice counts once)."""
        err = MissionError(message, mark, path, expected, suggestion)
        text = err.format()
        if text not in self._seen:
            self._seen.add(text)
            self.errors.append(err)

    def first_inherited(self, mark: Mark, path: str) -> bool:
        """True the first time a bad inherited value is met: it is reported once, where it is written."""
        if (mark, path) in self._inherited:
            return False
        self._inherited.add((mark, path))
        return True

    def unknown_keys(self, body: MarkedDict, allowed: list[str], path: str, what: str) -> None:
        """An error for each key of ``body`` not in ``allowed``, with the nearest allowed one as a hint."""
        for key in body:
            if key not in allowed:
                self.error(
                    f"unknown key '{key}' in {what}",
                    key_mark(body, key, body.mark),
                    f"{path}.{key}",
                    expected="one of " + ", ".join(allowed) if allowed else "no keys",
                    suggestion=suggest(str(key), allowed),
                )

    def attributes(self, body: Any, node_path: str, body_mark: Mark, what: str) -> MarkedDict | None:
        """The node's attributes as a mapping (empty when none are written); None if not a mapping."""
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

    def name(self, body: MarkedDict, node_path: str, fallback: str) -> str:
        """The node's ``name:`` (``fallback`` when absent or bad)."""
        name = body.get("name", fallback)
        if not isinstance(name, str) or not name:
            self.error(
                f"name must be a non-empty string, got {name!r}",
                value_mark(body, "name", body.mark),
                f"{node_path}.name",
                "a string",
            )
            return fallback
        return name

    def flag(self, body: MarkedDict, key: str, node_path: str, default: bool) -> bool:
        """A true/false attribute (``default`` when absent or bad)."""
        value = body.get(key, default)
        if not isinstance(value, bool):
            self.error(
                f"'{key}' must be true or false, got {value!r}",
                value_mark(body, key, body.mark),
                f"{node_path}.{key}",
                "true or false",
            )
            return default
        return value
