"""The mission file's sections and the value checks shared by sections and behaviour parameters.

A mission file has these top-level sections (all optional except ``tree`` in a mission; an included file
holds only ``version``, ``include`` and ``subtrees``):

``version``     the format version, 1
``backend``     which backend runs the mission (``type``) and its options
``vehicle``     the airframe the backend simulates or drives
``camera``      the depth+RGB camera (D455 defaults)
``parameters``  mission-wide behaviour parameters, inherited by every behaviour that declares them
``faults``      fault injection (flie_bt.faults): each listed fault's parameters, checked here
``safety``      the safety rules, the runner's and a link's (flie_bt.safety.SafetyParams)
``include``     library subtrees (``flie``) or other files providing subtrees
``subtrees``    named subtrees this file defines
``tree``        the root node

The keys of ``backend:`` (and, for backends that read them, ``vehicle:``/``camera:``) are the backend
type's (:mod:`flie_bt.config.backends`); ``faults:`` and ``safety:`` are read from their parameter
dataclasses; every value is checked by :mod:`flie_bt.config.fields`.
"""

from __future__ import annotations

from flie_bt.config.fields import dataclass_fields
from flie_bt.safety import SafetyParams

FORMAT_VERSION = 1

MISSION_SECTIONS = (
    "version",
    "backend",
    "vehicle",
    "camera",
    "parameters",
    "faults",
    "safety",
    "include",
    "subtrees",
    "tree",
)
INCLUDE_SECTIONS = ("version", "include", "subtrees")

#: The ``safety:`` section's keys, read from its parameter class so they cannot drift.
SAFETY_FIELDS = dataclass_fields(SafetyParams)
