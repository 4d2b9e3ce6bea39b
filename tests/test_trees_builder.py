"""The node syntax -> py_trees: composites, decorators, subtrees, parameter inheritance, remapping."""

from __future__ import annotations

import sys
from pathlib import Path

import py_trees
import pytest
from py_trees.common import OneShotPolicy, ParallelPolicy, Status

sys.path.insert(0, str(Path(__file__).parent / "data"))

from toy_behaviours import TOYS

from flie_bt.trees import MissionErrors, default_registry, load_mission_text
from flie_bt.trees.builder import BackendTimeout

D = py_trees.decorators


@pytest.fixture(scope="module")
def registry():
    return default_registry(TOYS)


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def build(tree: str, registry, extra: str = ""):
    text = (
        "backend: {type: scripted}\n"
        + extra
        + "tree:\n"
        + "\n".join("  " + line for line in tree.splitlines())
    )
    return load_mission_text(text, "t.yaml", registry)


def errors(tree: str, registry, extra: str = ""):
    with pytest.raises(MissionErrors) as info:
        build(tree, registry, extra)
    return info.value.errors


def by_name(root):
    return {n.name: n for n in root.iterate()}


def test_a_behaviour_by_name_alone_or_with_parameters(registry):
    root = build(
        "sequence:\n  children:\n    - Inspect\n    - Inspect: {name: Near, d_safety: 0.5}", registry
    ).root
    first, second = root.children
    assert (first.name, first.parameters["d_safety"]) == ("Inspect", 1.0)
    assert (second.name, second.parameters["d_safety"]) == ("Near", 0.5)


def test_composites_with_memory_defaults_and_flags(registry):
    root = build(
        "sequence:\n  name: Root\n  children:\n"
        "    - sequence: [Inspect]\n"
        "    - selector: [Inspect]\n"
        "    - fallback: {memory: true, children: [Inspect]}\n"
        "    - reactive_sequence: [Inspect]\n"
        "    - sequence: {memory: false, children: [Inspect]}",
        registry,
    ).root
    assert root.name == "Root" and root.memory is True  # a sequence resumes its running child by default
    kinds = [(type(c).__name__, c.memory) for c in root.children]
    assert kinds == [
        ("Sequence", True),
        ("Selector", False),  # a selector re-checks priorities every tick by default
        ("Selector", True),
        ("Sequence", False),
        ("Sequence", False),
    ]


@pytest.mark.parametrize(
    ("policy", "cls", "synchronise"),
    [
        ("success_on_all", ParallelPolicy.SuccessOnAll, True),
        ("SuccessOnAll", ParallelPolicy.SuccessOnAll, True),
        ("success_on_one", ParallelPolicy.SuccessOnOne, False),
    ],
)
def test_parallel_policies(registry, policy, cls, synchronise):
    root = build(f"parallel: {{policy: {policy}, children: [Inspect, Land]}}", registry).root
    assert isinstance(root, py_trees.composites.Parallel)
    assert type(root.policy) is cls and root.policy.synchronise is synchronise


def test_parallel_success_on_selected_with_synchronise(registry):
    root = build(
        "parallel:\n  policy: success_on_selected\n  synchronise: false\n  selected: [A]\n"
        "  children: [{Inspect: {name: A}}, {Inspect: {name: B}}]",
        registry,
    ).root
    assert isinstance(root.policy, ParallelPolicy.SuccessOnSelected)
    assert [c.name for c in root.policy.children] == ["A"] and root.policy.synchronise is False


def test_parallel_selected_must_name_a_child(registry):
    (error,) = errors(
        "parallel: {policy: success_on_selected, selected: [Nera], children: [{Inspect: {name: Near}}]}",
        registry,
    )
    assert error.path == "tree.parallel.selected[0]" and error.suggestion == "Near"


def test_success_on_one_has_no_synchronise(registry):
    (error,) = errors("parallel: {policy: success_on_one, synchronise: true, children: [Inspect]}", registry)
    assert error.path == "tree.parallel.synchronise"


@pytest.mark.parametrize(
    ("node", "cls", "attrs"),
    [
        ("repeat: {num_success: 3, child: Inspect}", D.Repeat, {"num_success": 3}),
        ("repeat: {child: Inspect}", D.Repeat, {"num_success": -1}),
        ("retry: {num_failures: 2, child: Inspect}", D.Retry, {"num_failures": 2}),
        ("timeout: {duration: 2.5, child: Inspect}", BackendTimeout, {"duration": 2.5}),
        ("one_shot: {child: Inspect}", D.OneShot, {"policy": OneShotPolicy.ON_COMPLETION}),
        (
            "one_shot: {policy: on_successful_completion, child: Inspect}",
            D.OneShot,
            {"policy": OneShotPolicy.ON_SUCCESSFUL_COMPLETION},
        ),
        ("inverter: {child: Inspect}", D.Inverter, {}),
        ("success_is_failure: {child: Inspect}", D.SuccessIsFailure, {}),
        ("success_is_running: {child: Inspect}", D.SuccessIsRunning, {}),
        ("failure_is_success: {child: Inspect}", D.FailureIsSuccess, {}),
        ("failure_is_running: {child: Inspect}", D.FailureIsRunning, {}),
        ("running_is_failure: {child: Inspect}", D.RunningIsFailure, {}),
        ("running_is_success: {child: Inspect}", D.RunningIsSuccess, {}),
        ("pass_through: {child: Inspect}", D.PassThrough, {}),
        ("count: {child: Inspect}", D.Count, {}),
        ("condition: {status: FAILURE, child: Inspect}", D.Condition, {"succeed_status": Status.FAILURE}),
        (
            "status_to_blackboard: {variable: /x/status, child: Inspect}",
            D.StatusToBlackboard,
            {"key": "/x/status"},
        ),
    ],
)
def test_decorators(registry, node, cls, attrs):
    root = build(node, registry).root
    assert type(root) is cls
    assert root.decorated.name == "Inspect"
    for key, value in attrs.items():
        assert getattr(root, key) == value


def test_a_decorator_needs_its_child(registry):
    (error,) = errors("inverter: {name: Not}", registry)
    assert error.path == "tree.inverter" and "missing 'child'" in error.message


def test_eternal_guard_on_a_blackboard_condition(registry):
    root = build(
        "eternal_guard:\n  condition: {variable: /flie/engaged, operator: '==', value: true}\n"
        "  child: {TickCounter: {duration: 5}}",
        registry,
    ).root
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()
    tree.tick()
    assert root.status == Status.FAILURE  # not written yet: the guard does not hold
    py_trees.blackboard.Blackboard.set("/flie/engaged", True)
    tree.tick()
    assert root.status == Status.RUNNING
    py_trees.blackboard.Blackboard.set("/flie/engaged", False)
    tree.tick()
    assert root.status == Status.FAILURE and root.decorated.status == Status.INVALID


def test_eternal_guard_on_a_function(registry):
    root = build("eternal_guard: {condition: 'operator:not_', child: Success}", registry).root
    assert root.condition is __import__("operator").not_


def test_timeout_uses_the_backend_clock(registry):
    root = build("timeout: {duration: 1.0, child: Running}", registry).root

    class Clock:
        now = 100.0

        def time(self):
            return self.now

    clock = Clock()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(backend=clock)
    tree.tick()
    assert root.status == Status.RUNNING
    clock.now = 100.9
    tree.tick()
    assert root.status == Status.RUNNING
    clock.now = 101.1
    tree.tick()
    assert root.status == Status.FAILURE and root.feedback_message == "timed out"


def test_py_trees_simple_behaviours(registry):
    root = build(
        "sequence:\n  children:\n"
        "    - Success\n"
        "    - TickCounter: {duration: 2, completion_status: FAILURE}\n"
        "    - SetBlackboardVariable: {variable: /x/a, value: 3}\n"
        "    - CheckBlackboardVariableValue: {variable: /x/a, operator: '>=', value: 2}\n"
        "    - Periodic: {n: 2}",
        registry,
    ).root
    kinds = [type(c).__name__ for c in root.children]
    assert kinds == [
        "Success",
        "TickCounter",
        "SetBlackboardVariable",
        "CheckBlackboardVariableValue",
        "Periodic",
    ]
    assert root.children[1].completion_status == Status.FAILURE
    assert root.children[3].check.value_generator() == 2


def test_a_py_trees_behaviour_choice_is_checked(registry):
    (error,) = errors("TickCounter: {duration: 2, completion_status: DONE}", registry)
    assert error.path == "tree.TickCounter.completion_status" and "'SUCCESS'" in error.expected


def test_parameter_precedence_node_then_subtree_call_then_mission_then_default(registry):
    mission = build(
        "sequence:\n  children:\n"
        "    - Inspect: {name: Own, d_safety: 0.5}\n"
        "    - Survey: {gamma_h: 0.3}\n"
        "    - Outer: {d_safety: 3.0}\n"
        "    - Inspect: {name: Plain}",
        registry,
        extra=(
            "parameters: {d_safety: 2.0, level: 4}\n"
            "subtrees:\n"
            "  Survey: {Inspect: {name: InSurvey}}\n"
            "  Outer:\n"
            "    sequence:\n"
            "      - Inspect: {name: InOuter}\n"
            "      - Inner: {d_safety: 4.0}\n"
            "      - Inspect: {name: Fixed, d_safety: 0.7}\n"
            "  Inner: {Inspect: {name: InInner}}\n"
        ),
    )
    nodes = by_name(mission.root)
    assert nodes["Own"].parameters == {"d_safety": 0.5, "gamma_h": 0.8, "hfov_deg": 86.0, "level": 4}
    assert nodes["InSurvey"].parameters["gamma_h"] == 0.3  # the call's override
    assert nodes["InSurvey"].parameters["d_safety"] == 2.0  # mission-wide
    assert nodes["InOuter"].parameters["d_safety"] == 3.0
    assert nodes["InInner"].parameters["d_safety"] == 4.0  # the innermost call wins
    assert nodes["Fixed"].parameters["d_safety"] == 0.7  # the node's own value wins over every call
    assert nodes["Plain"].parameters == {"d_safety": 2.0, "gamma_h": 0.8, "hfov_deg": 86.0, "level": 4}
    assert mission.parameters == {"d_safety": 2.0, "level": 4}


def test_yaml_reads_1e_3_as_a_string_but_a_float_parameter_accepts_it(registry):
    root = build("Inspect: {gamma_h: 1e-1}", registry).root
    assert root.parameters["gamma_h"] == pytest.approx(0.1)


def test_a_subtree_root_is_named_after_the_subtree_or_the_call(registry):
    mission = build(
        "sequence: [Survey, {Survey: {name: Again}}, {subtree: {id: Survey, name: Third}},\n"
        "           {subtree: Survey}]",
        registry,
        extra="subtrees:\n  Survey: {sequence: [Inspect, Land]}\n",
    )
    assert [c.name for c in mission.root.children] == ["Survey", "Again", "Third", "Survey"]
    assert [type(c).__name__ for c in mission.root.children[0].children] == ["Standoff", "Descend"]


def test_a_subtree_definition_may_carry_a_doc(registry):
    mission = build(
        "Survey",
        registry,
        extra="subtrees:\n  Survey:\n    doc: look around\n    tree: {sequence: [Inspect]}\n",
    )
    assert mission.root.name == "Survey"


def test_remapping_composes_through_subtrees_inner_first(registry):
    mission = build(
        "sequence:\n  children:\n"
        "    - Outer: {remap: {/flie/uav/cloud: /uav2/cloud, pose: /uav2/pose}}\n"
        "    - Inspect: {name: Free, remap: {poi: /mine/poi}}",
        registry,
        extra=(
            "subtrees:\n"
            "  Outer:\n"
            "    sequence: [{Inspect: {name: A, remap: {cloud: /flie/uav/cloud}}}, {Inspect: {name: B}}]\n"
        ),
    )
    nodes = by_name(mission.root)
    assert nodes["A"].remappings == {"/flie/cloud": "/uav2/cloud", "/flie/pose": "/uav2/pose"}
    assert nodes["B"].remappings == {"/flie/pose": "/uav2/pose"}
    assert nodes["Free"].remappings == {"/flie/poi": "/mine/poi"}


def test_a_subtree_remap_of_a_key_nobody_declares_is_an_error(registry):
    (error,) = errors(
        "Survey: {remap: {clod: /x}}", registry, extra="subtrees:\n  Survey: {sequence: [Inspect]}\n"
    )
    assert error.path == "tree.Survey.remap.clod" and error.suggestion == "cloud"


def test_a_users_own_behaviour_by_module_and_class(registry):
    root = build(
        "sequence:\n  children:\n"
        "    - toy_behaviours:Climb: {altitude: 2.0}\n"
        "    - py_trees.behaviours:Success",
        registry,
    ).root
    climb, success = root.children
    assert (climb.name, climb.parameters) == ("Climb", {"altitude": 2.0})
    assert type(success) is py_trees.behaviours.Success


def test_a_plain_py_trees_class_is_checked_by_its_constructor(registry):
    root = build("py_trees.behaviours:Periodic: {n: 3}", registry).root
    assert root.period == 3
    missing, unknown = errors("py_trees.behaviours:Periodic: {m: 3}", registry)  # in file order
    assert "unknown parameter 'm'" in unknown.message
    assert "missing required parameter 'n'" in missing.message


def test_not_a_behaviour_class(registry):
    (error,) = errors("py_trees.common:Status", registry)
    assert "not a py_trees.behaviour.Behaviour subclass" in error.message


def test_a_constructor_error_is_reported_at_the_node(registry):
    (error,) = errors("toy_behaviours:Fragile: {explode: true}", registry)
    assert error.path == "tree.toy_behaviours:Fragile"
    assert "could not be built: ValueError: boom" in error.message


def test_subtree_names_cannot_shadow_behaviours_or_composites(registry):
    errs = errors("Land", registry, extra="subtrees:\n  Inspect: Land\n  sequence: Land\n")
    assert {e.path for e in errs} == {"subtrees.Inspect", "subtrees.sequence"}


def test_the_camera_field_of_view_is_inherited_below_the_mission_parameters(registry):
    mission = load_mission_text(
        "backend: {type: scripted}\ncamera: {hfov_deg: 70}\nparameters: {d_safety: 1.5}\n"
        "tree: {sequence: [Inspect, {Inspect: {name: Own, hfov_deg: 60}}]}\n",
        "c.yaml",
        registry,
    )
    first, own = mission.root.children
    assert (first.parameters["hfov_deg"], first.parameters["d_safety"]) == (70.0, 1.5)
    assert own.parameters["hfov_deg"] == 60.0
    with_mission = load_mission_text(
        "backend: {type: scripted}\ncamera: {hfov_deg: 70}\nparameters: {hfov_deg: 80}\ntree: Inspect\n",
        "c.yaml",
        registry,
    )
    assert with_mission.root.parameters["hfov_deg"] == 80.0


def test_a_new_decorator_or_composite_is_one_table_entry(registry, monkeypatch):
    """The builder, the unknown-key check and the reserved subtree names all read the two tables."""
    from flie_bt.trees.composites import COMPOSITES, Composite, with_memory
    from flie_bt.trees.decorators import DECORATORS, DecoratorSpec

    monkeypatch.setitem(DECORATORS, "retry_twice", DecoratorSpec(D.Retry, ("num_failures",)))
    monkeypatch.setitem(
        COMPOSITES,
        "memory_selector",
        Composite("Selector", ("memory",), with_memory(py_trees.composites.Selector, True)),
    )
    root = build("memory_selector: [{retry_twice: {num_failures: 2, child: Land}}]", registry).root
    assert isinstance(root, py_trees.composites.Selector) and root.memory and root.name == "Selector"
    (retry,) = root.children
    assert isinstance(retry, D.Retry) and (retry.name, retry.num_failures) == ("RetryTwice", 2)
    (error,) = errors("retry_twice: {tries: 2, child: Land}", registry)
    assert error.path == "tree.retry_twice.tries" and error.expected == "one of name, child, num_failures"
    errs = errors("Land", registry, extra="subtrees:\n  retry_twice: Land\n")
    assert [e.path for e in errs] == ["subtrees.retry_twice"]
