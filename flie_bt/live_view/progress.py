"""What the live view's status block says: read from the tree, the backend, the blackboard, the runner."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import py_trees

from flie_bt import keys


@dataclass(frozen=True)
class Progress:
    """What the status block says, read from the tree, the backend, the blackboard and the runner."""

    sim: float  # s of backend time since the first tick
    limit: float  # s, the mission time limit
    wall: float  # s of wall time since the first tick
    ticks: int
    root: str  # the root's status
    active: str
    feedback: str
    structures: int  # finished
    level: int
    loop_views: int  # view poses of the current loop (level)
    views: int  # view poses of the current structure, every level
    phase: str  # the last exploration policy, '' before any
    scene: tuple[float, float, bool] | None  # (similarity, threshold, revisit) of the last scored frame
    safety: int  # safety interventions so far
    message: str  # the runner's last message ('' while there is none)


def _read(key: keys.Key, default: Any = None) -> Any:
    return py_trees.blackboard.Blackboard.storage.get(key.name, default)


def _count(value: Any) -> int:
    """An int, the length of a list, or 0 for anything else (a key another layer may not write yet)."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int | float) and math.isfinite(value):
        return int(value)
    try:
        return len(value)
    except TypeError:
        return 0


def read_progress(
    tree: py_trees.trees.BehaviourTree,
    backend: Any,
    ticks: int,
    *,
    sim: float,
    wall: float,
    limit: float,
    messages: Sequence[str],
) -> Progress:
    """The :class:`Progress` now; blackboard keys not written yet count as zero."""
    tip = tree.tip()
    scene = _read(keys.SCENE)
    score = None
    if scene is not None and hasattr(scene, "similarity"):
        score = (float(scene.similarity), float(scene.threshold), bool(getattr(scene, "revisit", False)))
    return Progress(
        sim=sim,
        limit=limit,
        wall=wall,
        ticks=ticks,
        root=tree.root.status.value,
        active=tip.name if tip is not None else "-",
        feedback=(tip.feedback_message or "").replace("\n", " ") if tip is not None else "",
        structures=_count(_read(keys.STRUCTURES, 0)),
        level=_count(_read(keys.INSPECTION_LEVEL, 0)),
        loop_views=_count(_read(keys.INSPECTION_LEVEL_POIS, ())),
        views=_count(_read(keys.INSPECTION_POIS, ())),
        phase=str(_read(keys.PHASE, "") or ""),
        scene=score,
        safety=_count(_read(keys.SAFETY_INTERVENTIONS, 0)),
        message=messages[-1] if messages else "",
    )
