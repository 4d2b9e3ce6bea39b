"""Parameter declarations: conversion, bounds, required/optional, unknown names with suggestions, docs."""

from __future__ import annotations

import math

import pytest

from flie_bt.behaviours import BEHAVIOURS
from flie_bt.behaviours.parameters import (
    REQUIRED,
    Parameter,
    ParameterError,
    markdown_table,
    resolve,
    suggest,
)

ALT = Parameter("altitude", float, 1.0, "m", 0.1, 10.0, doc="Take-off altitude.")
POS = Parameter("position", tuple, None, "m", length=3)
MODE = Parameter("mode", str, "fast", choices=("fast", "slow"))
COUNT = Parameter("count", int, REQUIRED, minimum=0)
FLAG = Parameter("flag", bool, False)


def test_float_accepts_ints_and_converts():
    assert ALT.validate(2) == 2.0 and isinstance(ALT.validate(2), float)


@pytest.mark.parametrize("bad", [True, "1.0", None, math.nan, 0.05, 11.0, [1.0]])
def test_float_rejects_bools_strings_nan_and_out_of_range(bad):
    with pytest.raises(ParameterError) as info:
        ALT.validate(bad)
    assert info.value.parameter == "altitude"
    assert "float in [0.1, 10] m" in str(info.value)


def test_int_rejects_fractions_and_bools_but_accepts_integral_floats():
    assert COUNT.validate(3.0) == 3
    for bad in (2.5, True, -1):
        with pytest.raises(ParameterError):
            COUNT.validate(bad)


def test_tuple_converts_each_element_and_checks_length():
    assert POS.validate([1, 2, 3]) == (1.0, 2.0, 3.0)
    assert POS.validate(None) is None  # optional: default None
    for bad in ([1, 2], "abc", [1, 2, "x"]):
        with pytest.raises(ParameterError):
            POS.validate(bad)


def test_choices_and_bools():
    assert MODE.validate("slow") == "slow"
    with pytest.raises(ParameterError, match="not an allowed choice"):
        MODE.validate("medium")
    with pytest.raises(ParameterError):
        FLAG.validate(1)


def test_declaration_errors():
    with pytest.raises(TypeError):
        Parameter("x", list)
    with pytest.raises(TypeError):
        Parameter("x", tuple)  # no length
    with pytest.raises(ParameterError):
        Parameter("x", float, default="one")  # a default is validated too


def test_resolve_fills_defaults_and_names_the_nearest_parameter():
    values = resolve((ALT, COUNT, POS), {"count": 2}, owner="TakeOff")
    assert values == {"altitude": 1.0, "count": 2, "position": None}
    with pytest.raises(
        ParameterError, match=r"unknown parameter 'altitud'; did you mean 'altitude'\?"
    ) as info:
        resolve((ALT, COUNT), {"count": 1, "altitud": 2.0}, owner="TakeOff")
    assert info.value.parameter == "altitud"
    with pytest.raises(ParameterError, match="missing required parameter 'count'"):
        resolve((ALT, COUNT), {}, owner="X")
    with pytest.raises(ParameterError, match=r"^X: parameter 'altitude'"):
        resolve((ALT, COUNT), {"count": 1, "altitude": -1}, owner="X")


def test_required_and_expected_descriptions():
    assert COUNT.required and not ALT.required
    assert POS.expected == "tuple[float x3] m (or null)"
    assert repr(REQUIRED) == "REQUIRED" and not REQUIRED


def test_suggest():
    assert suggest("d_safty", ["d_safety", "gamma_h"]) == "d_safety"
    assert suggest("zzz", ["d_safety"]) is None


def test_every_shipped_behaviour_declares_documented_parameters():
    for name, cls in BEHAVIOURS.items():
        names = [p.name for p in cls.PARAMETERS]
        assert len(names) == len(set(names)), name
        for p in cls.PARAMETERS:
            assert p.doc, f"{name}.{p.name} has no doc"
            assert not p.required, f"{name}.{p.name}: shipped behaviours need defaults"
        table = markdown_table(cls.PARAMETERS)
        assert all(f"`{n}`" in table for n in names)


def test_the_reference_page_shows_the_current_tables():
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "behaviours.md").read_text()
    for name, cls in BEHAVIOURS.items():
        assert f"**{name}**" in page or f"### {name}" in page, name
        if cls.PARAMETERS:
            assert markdown_table(cls.PARAMETERS) in page, f"docs/behaviours.md: {name}'s table is stale"
