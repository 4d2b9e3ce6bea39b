"""The registry: FLIE behaviours, py_trees' own behaviours, and users' classes by module:Class."""

from __future__ import annotations

import py_trees
import pytest

from flie_bt.behaviours import BEHAVIOURS
from flie_bt.trees.registry import Registry, default_registry, is_required, resolve_dotted


def test_the_flie_behaviours_are_registered_with_their_declarations():
    registry = default_registry()
    for name, cls in BEHAVIOURS.items():
        node_type = registry.get(name)
        assert node_type.parameters == tuple(cls.PARAMETERS)
        assert node_type.remappable
        assert set(node_type.keys) == {k.name for k in (*cls.READS, *cls.WRITES)}


def test_py_trees_simple_behaviours_are_offered():
    registry = default_registry()
    for name in (
        "Success",
        "Failure",
        "Running",
        "Dummy",
        "TickCounter",
        "SetBlackboardVariable",
        "CheckBlackboardVariableValue",
        "WaitForBlackboardVariableValue",
    ):
        assert name in registry.names()
    behaviour = registry.get("TickCounter").factory(name="T", duration=3, completion_status="FAILURE")
    assert isinstance(behaviour, py_trees.behaviours.TickCounter) and behaviour.duration == 3


def test_dotted_names_resolve_once_and_are_cached():
    registry = Registry()
    node_type = registry.get("py_trees.behaviours:Periodic")
    assert registry.get("py_trees.behaviours:Periodic") is node_type
    (n,) = node_type.parameters
    assert n.name == "n" and n.type is int and is_required(n)
    assert "py_trees.behaviours:Periodic" not in registry.names()


@pytest.mark.parametrize(
    ("spec", "error"),
    [
        ("nomodule_xyz:Thing", ImportError),
        ("py_trees.behaviours:Nope", AttributeError),
        ("py_trees.common:Status", TypeError),
        ("no_colon", ImportError),
    ],
)
def test_bad_dotted_names(spec, error):
    with pytest.raises(error):
        resolve_dotted(spec)


def test_unknown_name_is_a_key_error():
    with pytest.raises(KeyError):
        Registry().get("Nothing")


def test_extra_classes_override_by_name():
    class Mine(py_trees.behaviours.Success):
        pass

    registry = default_registry({"Inspect": Mine})
    assert registry.get("Inspect").factory(name="x").__class__ is Mine
    assert "d_safety" in default_registry().all_parameter_names()
