"""FLIE behaviours for py_trees: sensing, inspection, scene recognition, exploration, flight, conditions.

``BEHAVIOURS`` maps the YAML names (the class names) to the classes; the mission loader builds its registry
from it. See docs/behaviours.md for parameters, blackboard keys (flie_bt.keys) and statuses.
"""

from __future__ import annotations

from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.conditions import InspectionEngaged, StructureInView
from flie_bt.behaviours.explore import ExploreE1, ExploreE2, ExploreE3, RejectTarget
from flie_bt.behaviours.flight import GoTo, Land, ReturnToBase, TakeOff
from flie_bt.behaviours.inspect import Inspect
from flie_bt.behaviours.look_back import LookBack
from flie_bt.behaviours.parameters import REQUIRED, Parameter, ParameterError
from flie_bt.behaviours.scene_recog import SceneRecog
from flie_bt.behaviours.sensing import GatherFrame, GatherPose

BEHAVIOURS: dict[str, type[FlieBehaviour]] = {
    cls.__name__: cls
    for cls in (
        GatherPose,
        GatherFrame,
        TakeOff,
        GoTo,
        ReturnToBase,
        Land,
        Inspect,
        LookBack,
        SceneRecog,
        ExploreE1,
        ExploreE2,
        ExploreE3,
        RejectTarget,
        StructureInView,
        InspectionEngaged,
    )
}
"""YAML name -> behaviour class (the mission loader's registry)."""

__all__ = [
    "BEHAVIOURS",
    "REQUIRED",
    "ExploreE1",
    "ExploreE2",
    "ExploreE3",
    "FlieBehaviour",
    "GatherFrame",
    "GatherPose",
    "GoTo",
    "Inspect",
    "InspectionEngaged",
    "Land",
    "LookBack",
    "Parameter",
    "ParameterError",
    "RejectTarget",
    "ReturnToBase",
    "SceneRecog",
    "StructureInView",
    "TakeOff",
]
