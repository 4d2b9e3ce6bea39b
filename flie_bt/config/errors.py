"""Mission-file errors that point at the exact place to fix.

A mission file is written by hand in the field; an error that says only "invalid" costs a flight. Each
:class:`MissionError` names the file, the line and column (1-based, as editors count), the key path inside
the document (``tree.sequence.children[2].Inspect.d_safty``), what was expected there, and for a misspelt
name the nearest valid one (``did you mean 'd_safety'?``), in the ``file:line:col:`` form that editors and
CI logs turn into links. The loader collects several errors per file before it gives up:
:class:`MissionErrors` carries them all.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Mark:
    """A position in a file: 1-based line and column."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


def display_path(path: os.PathLike[str] | str) -> str:
    """``path`` as an error message names it: relative to the working directory when it is below or
    beside it, else absolute."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # pragma: no cover - other drive on Windows
        return str(path)
    return rel if not rel.startswith(".." + os.sep + "..") else str(path)


def suggest(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate nearest to ``word`` (difflib ratio >= 0.6, case-insensitive), or None."""
    pool = sorted({str(c) for c in candidates})
    if not pool:
        return None
    lowered = {c.lower(): c for c in pool}
    if word.lower() in lowered and lowered[word.lower()] != word:
        return lowered[word.lower()]
    matches = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    return lowered[matches[0]] if matches else None


MAX_MESSAGE = 400  # characters: a message quoting a huge value keeps its start and its end


def _shorten(text: str) -> str:
    if len(text) <= MAX_MESSAGE:
        return text
    half = MAX_MESSAGE // 2
    return f"{text[:half]} ... ({len(text) - 2 * half} characters) ... {text[-half:]}"


class MissionError(Exception):
    """One problem in a mission file, located to the character.

    ``path`` is the key path from the document root (dots for keys, ``[i]`` for list items); ``expected``
    says what would have been valid; ``suggestion`` is the nearest valid name for a misspelling.
    """

    def __init__(
        self,
        message: str,
        mark: Mark | None = None,
        path: str = "",
        expected: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        self.message = _shorten(message)
        self.mark = mark
        self.path = path
        self.expected = expected
        self.suggestion = suggestion
        super().__init__(self.format())

    @property
    def file(self) -> str | None:
        """The file the error is in (None when it has no position)."""
        return self.mark.file if self.mark else None

    @property
    def line(self) -> int | None:
        """1-based line, or None."""
        return self.mark.line if self.mark else None

    @property
    def column(self) -> int | None:
        """1-based column, or None."""
        return self.mark.column if self.mark else None

    def format(self) -> str:
        """``file:line:col: error: path: message; expected ...; did you mean '...'?``."""
        parts = [f"{self.mark}: error: " if self.mark else "error: "]
        if self.path:
            parts.append(f"{self.path}: ")
        parts.append(self.message)
        if self.expected and f"expected {self.expected}" not in self.message:  # said once
            parts.append(f"; expected {self.expected}")
        if self.suggestion:
            parts.append(f"; did you mean '{self.suggestion}'?")
        return "".join(parts)

    def __str__(self) -> str:
        return self.format()


class FileErrors:
    """The errors found so far in one file, each located: one without a mark of its own points at line 1.

    A checker of one kind of file (a world, a campaign) adds its own checks to it and raises
    :class:`MissionErrors` with ``errors`` at the end, so that one reading reports every problem.
    """

    def __init__(self, file: str) -> None:
        self.top = Mark(file, 1, 1)
        self.errors: list[MissionError] = []

    def error(
        self,
        message: str,
        mark: Mark | None,
        path: str,
        expected: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        """Record one error at ``mark`` (else the file's top)."""
        self.errors.append(MissionError(message, mark or self.top, path, expected, suggestion))


class MissionErrors(Exception):  # noqa: N818 - a collection of MissionError
    """All the problems found in one load; raised once the loader has looked at everything it could."""

    def __init__(self, errors: Sequence[MissionError]) -> None:
        self.errors = list(errors)
        super().__init__(self.format())

    def format(self) -> str:
        """One error a line, followed by a count."""
        lines = [e.format() for e in self.errors]
        n = len(self.errors)
        lines.append(f"{n} error{'s' if n != 1 else ''}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.format()
