"""The bottom configuration layer: marks, located errors, YAML with marks, one field/dataclass builder,
the backend types. Missions, worlds, backends, behaviour parameters and campaign files all use it; it
imports nothing else of flie_bt.

- :mod:`.errors`: :class:`Mark`, :class:`MissionError` (file:line:col, key path, expected, did you mean),
  :class:`MissionErrors`, :func:`suggest`, :func:`display_path`
- :mod:`.marked_yaml`: :func:`load_yaml` / :func:`load_yaml_text` -> :class:`MarkedDict` /
  :class:`MarkedList`
- :mod:`.fields`: :class:`Field`, :func:`check_value`, :func:`check_fields`, :func:`dataclass_fields`,
  :func:`build`
- :mod:`.backends`: :class:`BackendType`, :func:`backend_type`, the run-loop keys
"""

from flie_bt.config.errors import Mark, MissionError, MissionErrors, display_path, suggest
from flie_bt.config.fields import Field, build, check_fields, check_value, dataclass_fields, describe
from flie_bt.config.marked_yaml import MarkedDict, MarkedList, load_yaml, load_yaml_text, plain

__all__ = [
    "Field",
    "Mark",
    "MarkedDict",
    "MarkedList",
    "MissionError",
    "MissionErrors",
    "build",
    "check_fields",
    "check_value",
    "dataclass_fields",
    "describe",
    "display_path",
    "load_yaml",
    "load_yaml_text",
    "plain",
    "suggest",
]
