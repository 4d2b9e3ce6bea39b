"""YAML with marks: every key, value and item knows its line and column; duplicates are reported."""

from __future__ import annotations

from flie_bt.config.errors import Mark
from flie_bt.config.marked_yaml import MarkedDict, MarkedList, load_yaml, load_yaml_text

TEXT = """\
a: 1
b:
  - x: {y: 2}
  - 3
c: &anchor {p: 1}
d: {<<: *anchor, q: 2}
"""


def test_mappings_and_lists_keep_their_marks():
    data, problems = load_yaml_text(TEXT, "f.yaml")
    assert problems == []
    assert isinstance(data, MarkedDict) and isinstance(data["b"], MarkedList)
    assert data.key_marks["b"] == Mark("f.yaml", 2, 1)
    assert data["b"].item_marks == [Mark("f.yaml", 3, 5), Mark("f.yaml", 4, 5)]
    assert data["b"][0]["x"].key_marks["y"] == Mark("f.yaml", 3, 9)
    assert data.value_marks["a"] == Mark("f.yaml", 1, 4)


def test_merge_keys_work_and_the_result_is_plain_data():
    data, _ = load_yaml_text(TEXT)
    assert data["d"] == {"p": 1, "q": 2}
    assert data == {"a": 1, "b": [{"x": {"y": 2}}, 3], "c": {"p": 1}, "d": {"p": 1, "q": 2}}


def test_a_duplicate_key_is_a_problem_at_the_second_one():
    data, problems = load_yaml_text("k: 1\nj: 0\nk: 2\n", "d.yaml")
    assert data["k"] == 2
    (problem,) = problems
    assert (problem.line, problem.column) == (3, 1)
    assert "first written at line 1, column 1" in problem.message


def test_a_syntax_error_is_located_with_where_the_construct_started():
    data, (problem,) = load_yaml_text("a: [1, 2\nb: 3\n", "s.yaml")
    assert data is None
    assert problem.file == "s.yaml" and problem.line == 2
    assert "started at line 1" in problem.message


def test_nothing_executable_is_constructed():
    data, (problem,) = load_yaml_text("a: !!python/object/apply:os.system ['true']\n", "x.yaml")
    assert data is None and "YAML syntax error" in problem.message


def test_load_yaml_from_a_file_names_it(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("tree: Land\n")
    data, problems = load_yaml(path, "shown.yaml")
    assert data.mark.file == "shown.yaml" and not problems


def test_an_empty_document_is_none():
    assert load_yaml_text("") == (None, [])


# Found by tests/test_fuzz_missions.py: each of these used to escape as a raw exception or a hang.
def test_an_alias_bomb_is_refused_before_it_is_built():
    bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)
    )
    data, (problem,) = load_yaml_text(bomb, "b.yaml")
    assert data is None and "alias bomb" in problem.message and problem.file == "b.yaml"


def test_a_recursive_alias_and_deep_nesting_are_errors():
    _, (problem,) = load_yaml_text("a: &a [*a]\n", "r.yaml")
    assert "recursive" in problem.message
    _, (problem,) = load_yaml_text("a: " + "[" * 150 + "]" * 150 + "\n", "d.yaml")
    assert "levels deep" in problem.message


def test_values_python_cannot_convert_are_located_errors():
    for text in ("a: 1\nb: " + "1" * 5000 + "\n", "a: 1\nb: 0x" + "f" * 5000 + "\n", "a: 1\nb: 2001-13-45\n"):
        data, (problem,) = load_yaml_text(text, "v.yaml")
        assert data is None and (problem.line, problem.column) == (2, 4)


def test_a_control_character_is_located():
    _, (problem,) = load_yaml_text("a: 1\nb: x\x07\n", "c.yaml")
    assert (problem.line, problem.column) == (2, 5) and "U+0007" in problem.message


def test_exponents_without_a_dot_are_numbers_as_in_yaml_1_2():
    data, _ = load_yaml_text("a: 1e-3\nb: 2E6\nc: '1e3'\nd: 1.5e3\n")
    assert data == {"a": 0.001, "b": 2e6, "c": "1e3", "d": 1500.0}


def test_an_unreadable_or_non_utf8_file_is_an_error(tmp_path):
    _, (problem,) = load_yaml(tmp_path)  # a directory
    assert "cannot read" in problem.message
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"a: 1\nb: \xff\n")
    _, (problem,) = load_yaml(bad)
    assert "UTF-8" in problem.message and (problem.line, problem.column) == (2, 4)
