"""Section fields and value checks; the PyBullet backend's keys come from its own dataclasses."""

from __future__ import annotations

import dataclasses

import pytest

from flie_bt.trees import schema
from flie_bt.trees.schema import Field, check_value, describe


@pytest.mark.parametrize(
    ("spec", "value", "ok", "converted"),
    [
        (Field("a", float, minimum=0.0), 2, True, 2.0),
        (Field("a", float), "1e-3", True, 0.001),
        (Field("a", float), True, False, None),
        (Field("a", float, minimum=0.0, maximum=1.0), 1.5, False, None),
        (Field("a", int), 3, True, 3),
        (Field("a", int), 3.0, False, None),
        (Field("a", bool), "yes", False, None),
        (Field("a", str, choices=("x", "y")), "x", True, "x"),
        (Field("a", str, choices=("x", "y")), "z", False, None),
        (Field("a", list, length=3), [1, 2, 3], True, [1.0, 2.0, 3.0]),
        (Field("a", list, length=3), [1, 2], False, None),
        (Field("a", object), {"any": 1}, True, {"any": 1}),
    ],
)
def test_check_value(spec, value, ok, converted):
    result, problem = check_value(value, spec)
    assert (problem is None) is ok
    if ok:
        assert result == converted


def test_describe_says_type_range_and_unit():
    assert describe(Field("d", float, minimum=0.2, maximum=20.0, unit="m")) == "a number in [0.2, 20] m"
    assert describe(Field("n", int, minimum=1)) == "an integer >= 1"
    assert describe(Field("p", list, length=3, unit="m")) == "a list of 3 numbers m"
    assert describe(Field("s", str, choices=("a", "b"))) == "one of 'a', 'b'"


def test_field_validate_follows_the_parameter_contract():
    spec = Field("x", float, 1.0, minimum=0.0)
    assert spec.validate(3) == 3.0 and not spec.required
    with pytest.raises(ValueError, match="out of range"):
        spec.validate(-1)
    assert Field("y", str).required


def test_known_backends():
    assert schema.backend_schema("scripted") is schema.SCRIPTED
    assert schema.backend_schema("nonsense") is None
    user = schema.backend_schema("my.pkg:make")
    assert user is not None and user.backend is None  # checked by the factory itself


def test_pybullet_keys_come_from_its_dataclasses():
    import flie_bt.backends.pybullet as pb

    spec = schema.backend_schema("pybullet")
    names = {f.name for f in spec.backend}
    assert {"type", "tick_period", "world"} <= names
    assert {f.name for f in dataclasses.fields(pb.SimulationParams)} <= names
    assert set(spec.nested) == set(pb.SECTIONS)
    assert {f.name for f in spec.camera} == {f.name for f in dataclasses.fields(pb.CameraParams)}


def test_dataclass_fields_maps_types():
    @dataclasses.dataclass
    class P:
        a: float = 1.0
        b: tuple[float, float, float] = (0.0, 0.0, 0.0)
        c: bool = False
        d: dict = dataclasses.field(default_factory=dict)

    fields = {f.name: f for f in schema.dataclass_fields(P)}
    assert fields["a"].type is float and fields["b"].length == 3 and fields["c"].type is bool
    assert fields["d"].type is object and fields["d"].default == {}


def test_without_the_pybullet_package_its_section_is_accepted_with_a_warning(monkeypatch, tmp_path):
    import sys

    from flie_bt.trees import check_mission

    monkeypatch.setitem(sys.modules, "flie_bt.backends.pybullet", None)  # import now fails
    spec = schema.backend_schema("pybullet")
    assert spec.backend is None and "ModuleNotFoundError" in spec.note
    (tmp_path / "w.yaml").write_text("name: w\n")
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text("backend: {type: pybullet, world: w.yaml, anything: 1}\ntree: Success\n")
    mission, errors, warnings = check_mission(mission_file)
    assert mission is not None and not errors
    assert "cannot be imported here" in warnings[0].message
