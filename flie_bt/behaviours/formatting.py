"""Values in feedback messages as people read them: positions in metres to the centimetre, angles in degrees.

A feedback message is what an operator reads in the live view and in ``tree.log``; a Python repr
(``ViewPose(position=array([ 1.11936756, ...]), yaw=-0.0363...)``) there is noise that wraps the line.
:func:`value` turns whatever a behaviour or a blackboard check has in hand into a short phrase.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

from flie_bt.behaviours.common import fmt_xyz

MAX_ITEMS = 4  # a longer list or tuple is summarised by its length
MAX_CHARS = 60  # a longer str() of an unknown object is cut


def degrees(angle: float) -> str:
    """``35°`` for an angle in radians (whole degrees; never ``-0°``)."""
    return f"{round(math.degrees(float(angle)))}°"  # an int: no sign on zero


def pose(position: Any, yaw: float | None = None) -> str:
    """``(1.12, -0.04, 0.96) yaw -2°``: a position (m, to the cm) and an optional yaw."""
    text = fmt_xyz(position)
    return text if yaw is None else f"{text} yaw {degrees(yaw)}"


def value(v: Any) -> str:
    """A short human phrase for ``v``; never a repr with ``array(`` or ``<... object at 0x...>``."""
    if v is None:
        return "none"
    if isinstance(v, enum.Enum):
        return str(v.value)
    if isinstance(v, bool | int | str):
        return str(v)
    if isinstance(v, float | np.floating):
        return f"{float(v):.3g}"
    if _has_pose(v):
        return pose(v.position, float(v.yaw))
    if isinstance(v, np.ndarray):
        return _array(v)
    if isinstance(v, list | tuple):
        if len(v) > MAX_ITEMS:
            return f"{len(v)} items"
        return "[" + ", ".join(value(item) for item in v) + "]"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        scalars = [
            f"{f.name} {value(getattr(v, f.name))}"
            for f in dataclasses.fields(v)
            if isinstance(getattr(v, f.name), bool | int | float | str | np.floating)
        ]
        return f"{type(v).__name__}({', '.join(scalars)})"
    text = str(v)
    if text.startswith("<") or not text:
        return type(v).__name__
    return text if len(text) <= MAX_CHARS else text[: MAX_CHARS - 1] + "…"


def _has_pose(v: Any) -> bool:
    position = getattr(v, "position", None)
    return isinstance(getattr(v, "yaw", None), float | int) and np.shape(position) == (3,)


def _array(a: np.ndarray) -> str:
    if a.shape == (3,) and np.issubdtype(a.dtype, np.number):
        return fmt_xyz(a)
    if a.size <= MAX_ITEMS and np.issubdtype(a.dtype, np.number):
        return "[" + ", ".join(f"{float(x):.3g}" for x in a.reshape(-1)) + "]"
    return f"{'x'.join(str(n) for n in a.shape)} array"
