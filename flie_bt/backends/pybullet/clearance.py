"""How far the vehicle is from every surface of the world: where contacts are possible at all.

The numpy integrator (:mod:`.rigid_body`) knows no contacts, so the backend lets PyBullet step the body
whenever its bounding sphere is within a margin of a box (the ground or a block): there PyBullet's
solver and contact points decide, exactly as when it steps every time. Everywhere else no contact can
exist, and the backend needs to ask again only after the vehicle has moved the clearance it had.
"""

from __future__ import annotations

import numpy as np

from flie_bt.boxes import box_signed_distances


class Clearance:
    """Distance from a sphere to the nearest of a set of boxes yawed about z (as the world's are)."""

    def __init__(self, centers: np.ndarray, halves: np.ndarray, yaws: np.ndarray, radius: float) -> None:
        """``centers``, ``halves`` (N, 3) and ``yaws`` (N,): the boxes (``scene.scene_boxes``);
        ``radius``: the sphere's (m), e.g. the vehicle's half diagonal."""
        self._centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        self._halves = np.asarray(halves, dtype=float).reshape(-1, 3)
        self._yaws = np.asarray(yaws, dtype=float).reshape(-1)
        self.radius = float(radius)

    def distance(self, centre: tuple[float, float, float] | np.ndarray) -> float:
        """Gap (m) between the sphere at ``centre`` and the nearest box; negative when they overlap."""
        gaps = box_signed_distances(centre, self._centers, self._halves, self._yaws)
        return float(gaps.min()) - self.radius
