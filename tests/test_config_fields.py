"""The one field/dataclass builder (flie_bt.config.fields) and the backend types (flie_bt.config.backends):
value checks, sections, dataclasses built with every error located; each backend's keys come from its own
dataclasses."""

from __future__ import annotations

import dataclasses

import pytest

from flie_bt.config import MarkedDict, MissionErrors, backends, build, check_fields, load_yaml_text
from flie_bt.config.fields import Field, check_value, dataclass_fields, describe


@dataclasses.dataclass(frozen=True)
class Inner:
    gain: float = 1.0


@dataclasses.dataclass(frozen=True)
class Outer:
    size: tuple[float, float] = (1.0, 1.0)
    count: int = 1
    inner: Inner = dataclasses.field(default_factory=Inner)

    def __post_init__(self):
        if self.count > 5:
            raise ValueError("count must be at most 5")


@dataclasses.dataclass(frozen=True)
class ToyParams:
    speed: float = dataclasses.field(default=1.0, metadata={"minimum": 0.0, "maximum": 3.0})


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
    with pytest.raises(ValueError, match="below minimum 0"):
        spec.validate(-1)
    assert Field("y", str).required


def test_known_backends():
    from flie_bt.backends import scripted

    assert set(backends.backend_names()) == {"scripted", "pybullet", "mavlink", "ros2"}
    assert backends.backend_type("scripted") is scripted.BACKEND
    assert backends.backend_type("nonsense") is None
    user = backends.schema_or_note("my.pkg:make")
    assert user is not None and user.backend is None  # checked by the factory itself


def test_pybullet_keys_come_from_its_dataclasses():
    import flie_bt.backends.pybullet as pb

    spec = backends.schema_or_note("pybullet")
    names = {f.name for f in spec.backend}
    assert "world" in names and not names & set(backends.RUN_LOOP_KEYS)  # the loader adds the run loop's
    assert {f.name for f in dataclasses.fields(pb.SimulationParams)} <= names
    assert set(spec.nested) == set(pb.SECTIONS)
    assert {f.name for f in spec.camera} == {f.name for f in dataclasses.fields(pb.CameraParams)}


def test_a_registered_backend_type_is_validated_and_built(tmp_path):
    from flie_bt.mission_run import backend_config, make_backend
    from flie_bt.trees import load_mission_text

    def factory(config):
        errors = []
        params = build(
            ToyParams, config.raw["backend"], "backend", None, errors, ignore=backends.RUN_LOOP_KEYS
        )
        if errors:
            raise MissionErrors(errors)
        return params

    schema = backends.BackendSchema(dataclass_fields(ToyParams))
    backends.register(backends.BackendType("toy", lambda: schema, factory))
    try:
        with pytest.raises(MissionErrors, match=r"backend.speed: expected a number in \[0, 3\], got 9"):
            load_mission_text("backend: {type: toy, speed: 9}\ntree: Success\n")
        mission = load_mission_text("backend: {type: toy, speed: 2}\ntree: Success\n")
        assert make_backend(backend_config(mission)) == ToyParams(2.0)
    finally:
        backends._registered.pop("toy")


def test_build_names_every_bad_key_and_builds_nested_dataclasses():
    data, _ = load_yaml_text("size: [2, 3]\ninner: {gain: 4e-1}\n", "f.yaml")
    assert build(Outer, data, "x", data.mark, []) == Outer((2.0, 3.0), 1, Inner(0.4))
    errors = []
    data, _ = load_yaml_text("size: [2]\ncont: 2\ninner: {gian: 1}\n", "f.yaml")
    assert build(Outer, data, "x", data.mark, errors) is None
    text = "\n".join(e.format() for e in errors)
    assert "f.yaml:1:7: error: x.size: expected a list of 2 numbers, got [2] (needs 2 finite numbers)" in text
    assert "f.yaml:2:1: error: x.cont: unknown key 'cont' in x" in text and "did you mean 'count'?" in text
    assert "f.yaml:3:9: error: x.inner.gian: unknown key 'gian' in x.inner" in text
    errors = []
    assert build(Outer, MarkedDict(count=7), "x", None, errors) is None
    assert errors[0].message == "count must be at most 5" and errors[0].path == "x"


def test_check_fields_fills_defaults_and_demands_required_keys():
    errors = []
    fields = (Field("a", float, 1.0), Field("b", str))
    assert check_fields({"b": "x"}, fields, "s", None, errors) == {"a": 1.0, "b": "x"}
    assert check_fields({}, fields, "s", None, errors, fill_defaults=False) == {}
    assert [e.message for e in errors] == ["missing required key 'b' in s"]


def test_dataclass_fields_maps_types():
    @dataclasses.dataclass
    class P:
        a: float = 1.0
        b: tuple[float, float, float] = (0.0, 0.0, 0.0)
        c: bool = False
        d: dict = dataclasses.field(default_factory=dict)

    fields = {f.name: f for f in dataclass_fields(P)}
    assert fields["a"].type is float and fields["b"].length == 3 and fields["c"].type is bool
    assert fields["d"].type is object and fields["d"].default == {}


def test_without_the_pybullet_package_its_section_is_accepted_with_a_warning(monkeypatch, tmp_path):
    import sys

    from flie_bt.trees import check_mission

    monkeypatch.setitem(sys.modules, "flie_bt.backends.pybullet", None)  # import now fails
    spec = backends.schema_or_note("pybullet")
    assert spec.backend is None and "ModuleNotFoundError" in spec.note
    (tmp_path / "w.yaml").write_text("name: w\n")
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text("backend: {type: pybullet, world: w.yaml, anything: 1}\ntree: Success\n")
    mission, errors, warnings = check_mission(mission_file)
    assert mission is not None and not errors
    assert "cannot be imported here" in warnings[0].message


def test_a_nested_sections_own_checks_fail_at_validation(tmp_path):
    from flie_bt.trees import check_mission

    (tmp_path / "m.yaml").write_text("backend: {type: scripted, ros2: {pose_type: tf}}\ntree: Success\n")
    _, errors, _ = check_mission(tmp_path / "m.yaml")
    (error,) = errors
    assert error.path == "backend.ros2" and "pose_type 'tf'" in error.message and error.line == 1
