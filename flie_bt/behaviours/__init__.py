"""FLIE behaviours for py_trees: sensing, inspection, scene recognition, exploration, flight, conditions.

``BEHAVIOURS`` maps the YAML names (the class names) to the classes; the mission loader builds its registry
from it. See docs/behaviours.md for parameters, blackboard keys and statuses.
"""

from __future__ import annotations

from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import REQUIRED, Parameter, ParameterError

BEHAVIOURS: dict[str, type[FlieBehaviour]] = {}

__all__ = ["BEHAVIOURS", "REQUIRED", "FlieBehaviour", "Parameter", "ParameterError"]
