"""Errors that name file, line, column, key path, what was expected and the nearest valid name."""

from __future__ import annotations

from flie_bt.config.errors import FileErrors, Mark, MissionError, MissionErrors, suggest


def test_format_is_editor_clickable():
    error = MissionError(
        "unknown parameter 'd_safty' of Inspect",
        Mark("m.yaml", 12, 7),
        "tree.sequence.children[2].Inspect.d_safty",
        expected="one of d_safety, gamma_h",
        suggestion="d_safety",
    )
    assert str(error) == (
        "m.yaml:12:7: error: tree.sequence.children[2].Inspect.d_safty: unknown parameter 'd_safty' of "
        "Inspect; expected one of d_safety, gamma_h; did you mean 'd_safety'?"
    )
    assert (error.file, error.line, error.column) == ("m.yaml", 12, 7)


def test_without_a_position():
    assert str(MissionError("bad")) == "error: bad"


def test_many_errors_are_listed_and_counted():
    errors = MissionErrors([MissionError("a", Mark("f", 1, 1)), MissionError("b", Mark("f", 2, 1))])
    assert str(errors).splitlines() == ["f:1:1: error: a", "f:2:1: error: b", "2 errors"]


def test_suggest_the_nearest_name():
    names = ["ExploreE1", "ExploreE2", "ExploreE3", "Inspect"]
    assert suggest("ExplorE2", names) == "ExploreE2"
    assert suggest("inspect", names) == "Inspect"  # case slips too
    assert suggest("Takeoff", names) is None
    assert suggest("x", []) is None


def test_a_file_s_errors_without_a_mark_point_at_its_first_line():
    found = FileErrors("w.yaml")
    found.error("expected a mapping", None, "", "a mapping of structures")
    found.error("unknown family 'twoer'", Mark("w.yaml", 3, 9), "families[0]", suggestion="tower")
    assert [str(e) for e in found.errors] == [
        "w.yaml:1:1: error: expected a mapping; expected a mapping of structures",
        "w.yaml:3:9: error: families[0]: unknown family 'twoer'; did you mean 'tower'?",
    ]
