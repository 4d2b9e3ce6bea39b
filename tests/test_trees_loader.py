"""Mission files end to end: valid files load, each class of mistake gives a located, helpful error."""

from __future__ import annotations

import sys
from pathlib import Path

import py_trees
import pytest

DATA = Path(__file__).parent / "data"
BAD = DATA / "bad"
ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(DATA))

from toy_behaviours import TOYS, Descend, Standoff  # noqa: E402

from flie_bt.trees import MissionErrors, check_mission, default_registry, load_mission, load_mission_text  # noqa: E402


@pytest.fixture(scope="module")
def registry():
    return default_registry(TOYS)


def errors_of(name, registry):
    mission, errors, _ = check_mission(BAD / name, registry)
    assert mission is None
    assert errors, f"{name} should not load"
    return errors


# file, line, column, key path, message fragment, suggestion (None: no suggestion expected)
BAD_FILES = [
    ("yaml_syntax.yaml", 5, 1, "", "YAML syntax error", None),
    ("duplicate_key.yaml", 5, 5, "", "duplicate key 'd_safety' (first written at line 4", None),
    ("unknown_section.yaml", 2, 1, "paramters", "unknown section", "parameters"),
    ("unknown_behaviour.yaml", 6, 9, "tree.sequence.children[1].ExplorE2", "unknown node type", "ExploreE2"),
    (
        "unknown_parameter.yaml",
        5,
        19,
        "tree.sequence.children[0].Inspect.d_safty",
        "unknown parameter",
        "d_safety",
    ),
    ("bad_type.yaml", 3, 23, "tree.Inspect.d_safety", "got 'far'", None),
    ("out_of_range.yaml", 4, 15, "tree.Inspect.d_safety", "above maximum 20", None),
    (
        "missing_required.yaml",
        5,
        9,
        "tree.sequence.children[0].GoTo",
        "missing required parameter 'altitude'",
        None,
    ),
    (
        "unknown_composite_key.yaml",
        4,
        5,
        "tree.sequence.memry",
        "unknown key 'memry' in a sequence",
        "memory",
    ),
    ("node_shape.yaml", 5, 9, "tree.sequence.children[0]", "indent d_safety under 'Inspect'", None),
    ("unknown_subtree.yaml", 5, 17, "tree.subtree.id", "unknown subtree 'Survy'", "Survey"),
    (
        "subtree_recursion.yaml",
        4,
        22,
        "subtrees.Inner.selector.children[0].Outer",
        "Outer -> Inner -> Outer",
        None,
    ),
    ("include_missing.yaml", 4, 5, "include[1]", "'lib/not_there.yaml' not found", None),
    ("unknown_library.yaml", 2, 11, "include[0]", "unknown subtree library 'fli'", "flie"),
    ("bad_override.yaml", 5, 12, "tree.Survey.d_safty", "no behaviour in subtree Survey", "d_safety"),
    ("bad_remap.yaml", 4, 13, "tree.Inspect.remap.clouds", "no blackboard key 'clouds'", "cloud"),
    ("unknown_mission_parameter.yaml", 4, 3, "parameters.gama_h", "no behaviour in this mission", "gamma_h"),
    ("bad_mission_parameter.yaml", 3, 13, "parameters.d_safety", "below minimum 0.2", None),
    ("backend_type.yaml", 2, 9, "backend.type", "unknown backend type 'pybulet'", "pybullet"),
    ("backend_key.yaml", 3, 3, "backend.tick_perod", "unknown key 'tick_perod'", "tick_period"),
    ("parallel_policy.yaml", 4, 13, "tree.parallel.policy", "unknown parallel policy", "success_on_all"),
    ("decorator_argument.yaml", 4, 15, "tree.timeout.duration", "bad duration -1", None),
    ("missing_tree.yaml", 1, 1, "tree", "missing 'tree' section", None),
    ("bad_module.yaml", 3, 3, "tree.no_such_module_xyz:Thing", "No module named 'no_such_module_xyz'", None),
    ("bad_version.yaml", 1, 10, "version", "unsupported format version 2", None),
]


@pytest.mark.parametrize(("name", "line", "column", "path", "fragment", "suggestion"), BAD_FILES)
def test_each_error_class_is_located_and_explained(registry, name, line, column, path, fragment, suggestion):
    errors = errors_of(name, registry)
    assert len(errors) == 1, [e.format() for e in errors]
    error = errors[0]
    assert error.file.endswith(name)
    assert (error.line, error.column) == (line, column)
    assert error.path == path
    assert fragment in error.message
    assert error.expected  # every error says what would have been valid
    assert error.suggestion == suggestion
    text = error.format()
    assert text.startswith(f"{error.file}:{line}:{column}: error: ")
    if suggestion:
        assert text.endswith(f"did you mean '{suggestion}'?")


@pytest.mark.parametrize(("composite", "suggestion"), [("parallel", "synchronise"), ("sequence", None)])
def test_the_american_spelling_is_pointed_to_the_key_that_exists(registry, composite, suggestion):
    """A parallel's `synchronize` is its `synchronise`; a sequence has neither, so no hint (the hint once
    offered the misspelling back: "did you mean 'synchronize'?")."""
    tree = f"tree:\n  {composite}:\n    synchronize: true\n    children: [Running]\n"
    text = "backend: {type: scripted}\n" + tree
    with pytest.raises(MissionErrors) as caught:
        load_mission_text(text, registry=registry)
    (error,) = caught.value.errors
    assert error.path == f"tree.{composite}.synchronize" and error.suggestion == suggestion


def test_an_include_cycle_is_reported_where_the_file_includes_back(registry):
    (error,) = errors_of("include_cycle.yaml", registry)
    assert error.file.endswith("include_cycle_c.yaml")
    assert (error.line, error.path) == (1, "include[0]")
    assert "include cycle: " in error.message
    assert error.message.count("include_cycle_b.yaml") == 2  # b -> c -> b


def test_several_errors_in_one_file_are_all_reported_in_file_order(registry):
    errors = errors_of("several_errors.yaml", registry)
    assert [(e.line, e.suggestion) for e in errors] == [(5, "d_safety"), (6, "ExploreE2"), (7, None)]
    assert "got 'maybe'" in errors[2].message


def test_an_inherited_bad_value_is_reported_once_where_it_is_written(registry):
    (error,) = errors_of("bad_mission_parameter.yaml", registry)  # used by Inspect and ExploreE2
    assert "inherited by Inspect at" in error.message


def test_load_mission_raises_with_every_error(registry):
    with pytest.raises(MissionErrors) as info:
        load_mission(BAD / "several_errors.yaml", registry)
    assert len(info.value.errors) == 3
    assert str(info.value).endswith("3 errors")


def test_a_missing_mission_file_is_an_error(registry):
    _, errors, _ = check_mission(BAD / "nope.yaml", registry)
    assert "not found" in errors[0].message


def test_a_missing_world_file_is_an_error(tmp_path, registry):
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text("backend: {type: pybullet, world: worlds/none.yaml}\ntree: Inspect\n")
    mission, (error,), _ = check_mission(mission_file, registry)
    assert mission is None
    assert "world file 'worlds/none.yaml' not found" in error.message
    assert (error.line, error.column, error.path) == (1, 34, "backend.world")


def test_includes_files_and_libraries_with_overrides(tmp_path, registry):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "survey.yaml").write_text(
        "include: [more.yaml]\nsubtrees:\n  Survey: {sequence: [Inspect, Deeper]}\n"
    )
    (tmp_path / "lib" / "more.yaml").write_text("subtrees:\n  Deeper: {ExploreE2: {name: Deep}}\n")
    (tmp_path / "m.yaml").write_text(
        "backend: {type: scripted}\n"
        "include:\n"
        "  - flie\n"
        "  - {file: lib/survey.yaml, parameters: {d_safety: 2.5}, remap: {cloud: /uav2/cloud}}\n"
        "tree: {sequence: [Survey, {Inspect: {name: Plain}}]}\n"
    )
    mission = load_mission(tmp_path / "m.yaml", registry)
    nodes = {n.name: n for n in mission.root.iterate()}
    assert nodes["Inspect"].parameters["d_safety"] == 2.5  # include-level override
    assert nodes["Deep"].parameters["d_safety"] == 2.5  # ... also through a nested include
    assert nodes["Plain"].parameters["d_safety"] == 1.0  # outside the include: the default
    assert nodes["Inspect"].remappings == {"/flie/cloud": "/uav2/cloud"}
    assert nodes["Plain"].remappings == {}
    assert {"FLIE", "FlieRound", "Inspection", "Exploration", "Survey", "Deeper"} <= set(mission.subtrees)


def test_a_diamond_include_loads_each_file_once(tmp_path, registry):
    (tmp_path / "common.yaml").write_text("subtrees:\n  Common: Inspect\n")
    (tmp_path / "a.yaml").write_text("include: [common.yaml]\nsubtrees:\n  A: Common\n")
    (tmp_path / "b.yaml").write_text("include: [common.yaml]\nsubtrees:\n  B: Common\n")
    (tmp_path / "m.yaml").write_text(
        "backend: {type: scripted}\ninclude: [a.yaml, b.yaml]\ntree: {sequence: [A, B]}\n"
    )
    mission = load_mission(tmp_path / "m.yaml", registry)
    assert [c.name for c in mission.root.children] == ["A", "B"]


def test_an_included_file_only_provides_subtrees(tmp_path, registry):
    (tmp_path / "lib.yaml").write_text("backend: {type: scripted}\nsubtrees:\n  S: Inspect\n")
    (tmp_path / "m.yaml").write_text("backend: {type: scripted}\ninclude: [lib.yaml]\ntree: S\n")
    _, errors, _ = check_mission(tmp_path / "m.yaml", registry)
    assert errors[0].file.endswith("lib.yaml")
    assert "an included file only provides subtrees" in errors[0].message


def test_a_subtree_defined_twice_names_the_first_definition(tmp_path, registry):
    (tmp_path / "lib.yaml").write_text("subtrees:\n  S: Inspect\n")
    (tmp_path / "m.yaml").write_text(
        "backend: {type: scripted}\ninclude: [lib.yaml]\nsubtrees:\n  S: Land\ntree: S\n"
    )
    _, errors, _ = check_mission(tmp_path / "m.yaml", registry)
    assert "defined twice (first at" in errors[0].message and "lib.yaml:2:3" in errors[0].message


def test_unused_subtrees_are_checked_too_but_may_leave_required_parameters_to_a_caller(registry):
    text = (
        "backend: {type: scripted}\n"
        "subtrees:\n"
        # GoTo needs an altitude: fine, a caller may give it; the misspelt parameter is an error
        "  Later: {sequence: [GoTo, {Inspect: {d_safty: 1}}]}\n"
        "tree: Land\n"
    )
    with pytest.raises(MissionErrors) as info:
        load_mission_text(text, "t.yaml", registry)
    (error,) = info.value.errors
    assert error.path == "subtrees.Later.sequence.children[1].Inspect.d_safty"


def test_sections_are_returned_checked(registry):
    mission = load_mission_text(
        "backend: {type: scripted, tick_period: 0.1, boxes: [{center: [1, 2, 3], size: [1, 1, 1]}]}\n"
        "vehicle: {max_speed: 2}\ncamera: {width: 64, height: 48}\nfaults: {depth_dropout: {fraction: 0.1}}\n"
        "tree: Inspect\n",
        registry=registry,
    )
    assert mission.backend["tick_period"] == 0.1 and mission.backend["seed"] == 0
    assert mission.backend["boxes"] == [{"center": [1, 2, 3], "size": [1, 1, 1]}]
    assert mission.vehicle == {"max_speed": 2.0}
    assert mission.camera == {"width": 64, "height": 48}
    assert mission.faults == {"depth_dropout": {"fraction": 0.1}}  # checked (tests/test_faults.py)


def test_a_bad_box_is_located(registry):
    with pytest.raises(MissionErrors) as info:
        load_mission_text(
            "backend:\n  type: scripted\n  boxes:\n    - {center: [1, 2], size: [1, 1, 1]}\ntree: Inspect\n",
            "w.yaml",
            registry,
        )
    (error,) = info.value.errors
    assert (error.line, error.path) == (4, "backend.boxes[0].center")


def test_the_shipped_mission_validates_and_has_the_flie_tree():
    mission = load_mission(ROOT / "missions" / "single_structure.yaml")
    names = [n.name for n in mission.root.iterate()]
    for name in (
        "GatherPose",
        "GatherFrame",
        "TakeOff",
        "FLIE",
        "Inspection",
        "SceneRecog",
        "Inspect",
        "ReturnToBase",
        "ExploreE1",
        "ExploreE2",
        "ExploreE3",
        "Approach",
        "Land",
    ):
        assert name in names
    assert mission.backend["type"] == "pybullet"
    assert mission.backend["world"] == "worlds/single_structure.yaml"
    inspect = next(n for n in mission.root.iterate() if n.name == "Inspect")
    assert inspect.parameters["d_safety"] == 1.0
    assert inspect.parameters["hfov_deg"] == 86.0  # from the camera section
    assert isinstance(mission.behaviour_tree(), py_trees.trees.BehaviourTree)


def test_toys_are_what_the_tests_think_they_are():
    assert TOYS["Inspect"] is Standoff and TOYS["Land"] is Descend


def test_including_a_file_again_with_overrides_is_an_error():
    text = (
        "backend: {type: scripted}\n"
        "include: [flie, {library: flie, parameters: {d_safety: 2.0}}]\n"
        "tree: FLIE\n"
    )
    with pytest.raises(MissionErrors) as info:
        load_mission_text(text, "twice.yaml")  # the real behaviours: FLIE needs them
    (error,) = info.value.errors
    assert (error.line, error.path) == (2, "include[1]") and "already included" in error.message


def test_the_documented_examples_validate():
    """docs/missions.md: the constructs' examples, gathered in one mission (tests/data/doc_examples.yaml)."""
    mission = load_mission(DATA / "doc_examples.yaml")
    names = {n.name for n in mission.root.iterate()}
    assert {"InspectNear", "TargetFound", "Watchdog", "CloseSurvey", "Survey2", "Other"} <= names


# Found by tests/test_fuzz_missions.py: each of these used to end in a raw exception.
MISSIONS = Path(__file__).resolve().parents[1] / "missions"
FUZZ_FOUND = {
    "empty file": ("# only a comment\n", "missing 'backend'"),
    "guard operator list": (
        "backend: {type: scripted}\ntree:\n  eternal_guard:\n"
        "    condition: {variable: a, operator: [1], value: 1}\n    child: Success\n",
        "unknown operator",
    ),
    "parallel selected list": (
        "backend: {type: scripted}\ntree:\n  parallel:\n    policy: success_on_selected\n"
        "    selected: [[1]]\n    children: [Success]\n",
        "no child named",
    ),
    "timeout nan": (
        "backend: {type: scripted}\ntree: {timeout: {duration: .nan, child: Success}}\n",
        "bad duration",
    ),
    "huge integer parameter": (
        "backend: {type: scripted}\ntree: {TakeOff: {altitude: 1" + "0" * 400 + "}}\n",
        "altitude",
    ),
    "nul in an include": ('backend: {type: scripted}\ninclude: ["a\\0b.yaml"]\ntree: Success\n', "usable"),
    "long include name": (
        "backend: {type: scripted}\ninclude: [" + "a" * 5000 + ".yaml]\ntree: Success\n",
        "usable",
    ),
    "infinite max_time": ("backend: {type: scripted, max_time: .inf}\ntree: Success\n", "not finite"),
    "empty dotted backend": ('backend: {type: ":"}\ntree: Success\n', "unknown backend type"),
    "unknown subtree, short form": (
        "backend: {type: scripted}\ntree: {subtree: Survey}\n",
        "unknown subtree 'Survey'",
    ),
}


@pytest.mark.parametrize("name", list(FUZZ_FOUND))
def test_inputs_the_fuzzer_found_are_located_errors(name):
    text, expected = FUZZ_FOUND[name]
    with pytest.raises(MissionErrors) as info:
        load_mission_text(text, "f.yaml", base_dir=MISSIONS)
    assert any(expected in e.message for e in info.value.errors), info.value
    assert all(e.file and e.line for e in info.value.errors)


def test_a_broken_world_file_is_reported_by_the_mission_check(tmp_path):
    (tmp_path / "w.yaml").write_text(
        "start: {position: [0, 0]}\nstructures: [{name: s, blocks: [{center: [1]}]}]\n"
    )
    mission = tmp_path / "m.yaml"
    mission.write_text("backend: {type: pybullet, world: w.yaml}\ntree: Success\n")
    _, errors, _ = check_mission(mission)
    assert [e.line for e in errors] == [2] and errors[0].file.endswith("w.yaml")
