"""Has the vehicle gone round the structure? The geometric half of a revisit (pure functions).

The paper closes an inspection loop on an ORB score alone. On plain (untextured) blocks ORB finds ~80
descriptors a frame and the score is noise: a false revisit half-way round cut the loop short (issue
13). A revisit therefore also needs the geometry of a loop: since the query image I_q was taken, the
vehicle's heading has turned through most of a full turn about the structure (the planner looks at the
structure, so the heading follows the way round), and the vehicle is back near where I_q was taken.

:class:`LoopProgress` is the explicit state: I_q's horizontal position, the last heading, the heading
turned through (signed sum of the wrapped frame-to-frame changes, so the direction round does not
matter) and the distance to I_q's position at this frame and at the previous one. Two judgements:

- :func:`gone_round` (``turn_deg``, ``radius``): the gate an ORB revisit must pass. The default 300° and
  1.5 m admit the loop's last corner (round the 1.2 m mock-up at 1 m standoff the vehicle is 1.25 m from
  I_q's position at 300°) and refuse anything half-way round (180°, the far side).
- :func:`closed_by_geometry` (``turn_deg``, ``radius``): the loop is closed without ORB: the heading has
  turned through ``turn_deg`` (345°: on the loop's first face the heading is I_q's again, so a full 360°
  may only be reached after the start) and the vehicle is within ``radius`` of I_q's position, or has
  just passed it (the distance grows again while still within ``pass_radius``), so a loop whose steps
  straddle the start still closes. Untextured structures complete full loops this way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flie_bt.angles import wrap_angle


@dataclass(frozen=True)
class LoopProgress:
    """Progress round the structure since I_q (positions horizontal, metres; angles radians)."""

    start_xy: tuple[float, float]
    last_yaw: float
    turned: float = 0.0
    distance: float = 0.0
    previous_distance: float = 0.0

    @property
    def turned_deg(self) -> float:
        """The heading turned through since I_q, unsigned, in degrees."""
        return math.degrees(abs(self.turned))


def start_loop(position: np.ndarray, yaw: float) -> LoopProgress:
    """The progress at I_q's capture pose."""
    p = np.asarray(position, dtype=float)
    return LoopProgress(start_xy=(float(p[0]), float(p[1])), last_yaw=float(yaw))


def advance(progress: LoopProgress, position: np.ndarray, yaw: float) -> LoopProgress:
    """The progress after one more frame captured at ``position`` with heading ``yaw``."""
    p = np.asarray(position, dtype=float)
    distance = math.hypot(float(p[0]) - progress.start_xy[0], float(p[1]) - progress.start_xy[1])
    return LoopProgress(
        start_xy=progress.start_xy,
        last_yaw=float(yaw),
        turned=progress.turned + float(wrap_angle(float(yaw) - progress.last_yaw)),
        distance=distance,
        previous_distance=progress.distance,
    )


def gone_round(progress: LoopProgress, turn_deg: float, radius: float) -> bool:
    """Turned through ``turn_deg`` since I_q, within ``radius`` (m, horizontal; 0 = any) of its position."""
    if progress.turned_deg < turn_deg - 1e-6:
        return False
    return radius <= 0.0 or progress.distance <= radius


def closed_by_geometry(progress: LoopProgress, turn_deg: float, radius: float, pass_radius: float) -> bool:
    """The loop has closed on geometry alone: turned through ``turn_deg`` and back at I_q's position.

    Back: within ``radius`` (m) of it, or just past it (farther than at the previous frame, which was
    within ``pass_radius``). ``turn_deg`` 0 switches the rule off; ``radius`` 0 drops the position test.
    """
    if turn_deg <= 0.0 or progress.turned_deg < turn_deg - 1e-6:
        return False
    if radius <= 0.0 or progress.distance <= radius:
        return True
    return progress.distance > progress.previous_distance and progress.previous_distance <= pass_radius
