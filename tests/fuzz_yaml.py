"""Hypothesis strategies that damage YAML documents the way hands (and editors) do.

Shared by tests/test_fuzz_missions.py and tests/test_fuzz_worlds.py. Two kinds of damage:

- *structural*: the shipped file is parsed, then keys are deleted or renamed, values replaced by wrong
  types, huge / negative / NaN / infinite numbers, unicode, deeply nested lists, lists where mappings are
  expected (and back), before it is written out again;
- *textual*: characters deleted or inserted, lines duplicated (duplicate keys) or re-indented, the file
  cut short, a bounded anchor/alias bomb pasted in.

Every strategy is bounded (sizes, depths, bomb fan-out) so that a run stays fast and deterministic.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import yaml
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st


def fuzz_settings(max_examples: int) -> settings:
    """Deterministic, database-free hypothesis settings for the loader fuzz tests."""
    return settings(
        max_examples=max_examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
    )


# Values a wrong hand (or a script) puts where a number, string or mapping was expected.
NASTY_SCALARS = st.one_of(
    st.sampled_from(
        [
            None,
            True,
            False,
            0,
            -1,
            -(10**6),
            10**400,
            -(10**400),
            1e308,
            -1e308,
            1e-320,
            math.nan,
            math.inf,
            -math.inf,
            "",
            " ",
            "nan",
            "1e999",
            "-1e-3",
            "0x1F",
            "yes",
            "~",
            "\x00",
            "\u202e\u0645\u0631\u062d\u0628\u0627",
            "🚁" * 40,
            "a" * 3000,
            "../" * 60 + "etc/passwd",
            "os:system",
            "json:JSONDecoder",
            "flie_bt.behaviours:NotThere",
        ]
    ),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)


def _deep(depth: int, leaf: Any, kind: str) -> Any:
    value = leaf
    for _ in range(depth):
        value = [value] if kind == "list" else {"k": value}
    return value


NASTY_VALUES = st.one_of(
    NASTY_SCALARS,
    st.lists(NASTY_SCALARS, max_size=4),
    st.dictionaries(st.text(max_size=6), NASTY_SCALARS, max_size=3),
    st.builds(_deep, st.integers(1, 60), NASTY_SCALARS, st.sampled_from(["list", "map"])),
)

NASTY_KEYS = st.one_of(
    st.text(max_size=10),
    st.sampled_from(["", "children", "child", "name", "tree", "faults", "Inspect", "d_safty", "type"]),
    st.integers(-3, 3),
    st.none(),
    st.booleans(),
)


def paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (a tuple of keys and indices) to a node of ``doc``, the root included."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += paths(v, (*prefix, i))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def _set(doc: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


OPS = ("delete", "rename", "replace", "wrap_list", "to_mapping", "to_list", "swap", "duplicate_item")


@st.composite
def structural_edit(draw: st.DrawFn, base: Any) -> Any:
    """``base`` (a plain document) after one to three random structural edits."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        all_paths = paths(doc)
        path = all_paths[draw(st.integers(0, len(all_paths) - 1))]
        op = draw(st.sampled_from(OPS))
        node = _get(doc, path)
        parent = _get(doc, path[:-1]) if path else None
        if op == "delete" and path:
            del parent[path[-1]]
        elif op == "rename" and path and isinstance(parent, dict):
            key = path[-1]
            new = draw(
                st.one_of(
                    NASTY_KEYS,
                    st.just(str(key)[:-1]),
                    st.just(str(key) + "s"),
                    st.just(str(key).upper()),
                )
            )
            try:
                hash(new)
            except TypeError:  # pragma: no cover - NASTY_KEYS are hashable
                continue
            parent[new] = parent.pop(key)
        elif op == "replace":
            doc = _set(doc, path, draw(NASTY_VALUES))
        elif op == "wrap_list":
            doc = _set(doc, path, [node])
        elif op == "to_mapping" and isinstance(node, list):
            doc = _set(doc, path, {str(i): v for i, v in enumerate(node)})
        elif op == "to_list" and isinstance(node, dict):
            doc = _set(doc, path, list(node.values()) if draw(st.booleans()) else list(node.items()))
        elif op == "swap" and path:
            other = all_paths[draw(st.integers(0, len(all_paths) - 1))]
            if other and other[: len(path)] != path and path[: len(other)] != other:
                a, b = copy.deepcopy(_get(doc, other)), copy.deepcopy(node)
                doc = _set(doc, path, a)
                doc = _set(doc, other, b)
        elif op == "duplicate_item" and isinstance(node, list) and node:
            node.append(copy.deepcopy(node[draw(st.integers(0, len(node) - 1))]))
    return doc


def dump(doc: Any) -> str:
    """YAML text of a plain document (unicode kept, key order kept)."""
    try:
        return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False, width=100)
    except yaml.YAMLError:  # e.g. a key PyYAML cannot represent: fall back to repr-ish text
        return str(doc)


BOMB = "lol0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"lol{i}: &a{i} [{', '.join(f'*a{i - 1}' for _ in range(10))}]\n" for i in range(1, 9)
)
"""A billion-laughs document: 10**9 leaves once every alias is expanded (a few hundred bytes as text)."""

SNIPPETS = [
    ":",
    "- ",
    "[",
    "]",
    "{",
    "}",
    "&x ",
    "*x",
    "*nope",
    "!!python/object:os.system ",
    "!tag ",
    "\t",
    "'",
    '"',
    "#",
    "? ",
    "|",
    ">",
    "%YAML 1.1\n",
    "---\n",
    "...\n",
    "\x00",
    "\ufeff",
    "\u2028",
    "=",
    ": {",
    "<<: *x\n",
    ": &x [*x]",
]


@st.composite
def text_edit(draw: st.DrawFn, text: str) -> str:
    """``text`` after one or two random edits of its characters and lines."""
    for _ in range(draw(st.integers(1, 2))):
        op = draw(
            st.sampled_from(
                ["delete", "insert", "dup_line", "indent", "dedent", "truncate", "bomb", "swap_lines"]
            )
        )
        lines = text.split("\n")
        if op == "delete" and text:
            i = draw(st.integers(0, len(text) - 1))
            n = draw(st.integers(1, 20))
            text = text[:i] + text[i + n :]
        elif op == "insert":
            i = draw(st.integers(0, len(text)))
            piece = draw(st.one_of(st.sampled_from(SNIPPETS), st.text(max_size=4)))
            text = text[:i] + piece + text[i:]
        elif op == "dup_line" and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
            text = "\n".join(lines)
        elif op in ("indent", "dedent") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i] = "  " + lines[i] if op == "indent" else lines[i][2:]
            text = "\n".join(lines)
        elif op == "truncate" and text:
            text = text[: draw(st.integers(0, len(text) - 1))]
        elif op == "bomb":
            where = draw(st.sampled_from(["top", "value"]))
            if where == "top":
                text = BOMB + text
            else:
                i = draw(st.integers(0, max(0, len(lines) - 1)))
                lines.insert(i, BOMB.replace("\n", "\n" + " " * draw(st.sampled_from([0, 2, 4]))))
                text = "\n".join(lines)
        elif op == "swap_lines" and len(lines) > 1:
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
    return text


def damaged(base_text: str) -> st.SearchStrategy[str]:
    """Structural edits (re-dumped), textual edits of the original text, or both."""
    base = yaml.safe_load(base_text)
    structural = structural_edit(base).map(dump)
    return st.one_of(
        structural,
        text_edit(base_text),
        structural.flatmap(text_edit),
    )


def assert_located(errors: Any) -> None:
    """Every error names a file, a 1-based line and column, and none is an internal one."""
    assert errors, "an error was raised without any MissionError in it"
    for e in errors:
        assert isinstance(e.file, str) and e.file, e.format()
        assert e.line is not None and e.line >= 1, e.format()
        assert e.column is not None and e.column >= 1, e.format()
        text = e.format()
        assert "Traceback" not in text, text
        assert "internal error" not in text, text
