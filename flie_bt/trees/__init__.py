"""Mission files -> py_trees trees: the YAML format, its checks, the behaviour registry and the builder.

Public API::

    from flie_bt.trees import load_mission, check_mission, MissionErrors
    mission = load_mission("missions/single_structure.yaml")   # raises MissionErrors
    tree = mission.behaviour_tree()                             # py_trees.trees.BehaviourTree

The format is documented in docs/missions.md.
"""

from flie_bt.config.errors import Mark, MissionError, MissionErrors
from flie_bt.trees.loader import Mission, check_mission, library_names, load_mission, load_mission_text
from flie_bt.trees.registry import NodeType, Registry, default_registry

__all__ = [
    "Mark",
    "Mission",
    "MissionError",
    "MissionErrors",
    "NodeType",
    "Registry",
    "check_mission",
    "default_registry",
    "library_names",
    "load_mission",
    "load_mission_text",
]
