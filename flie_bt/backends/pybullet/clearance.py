"""How far the vehicle is from every surface of the world: where contacts are possible at all.

The numpy integrator (:mod:`.rigid_body`) knows no contacts, so the backend lets PyBullet step the body
whenever its bounding sphere is within a margin of a box (the ground or a block): there PyBullet's
solver and contact points decide, exactly as when it steps every time. Everywhere else no contact can
exist, and the backend needs to ask again only after the vehicle has moved the clearance it had.
"""

from __future__ import annotations

import numpy as np


class Clearance:
    """Distance from a sphere to the nearest of a set of boxes yawed about z (as the world's are)."""

    def __init__(self, centers: np.ndarray, halves: np.ndarray, yaws: np.ndarray, radius: float) -> None:
        """``centers``, ``halves`` (N, 3) and ``yaws`` (N,): the boxes (``scene.scene_boxes``);
        ``radius``: the sphere's (m), e.g. the vehicle's half diagonal."""
        self._centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        self._halves = np.asarray(halves, dtype=float).reshape(-1, 3)
        yaws = np.asarray(yaws, dtype=float).reshape(-1)
        self._cos, self._sin = np.cos(yaws), np.sin(yaws)
        self.radius = float(radius)

    def distance(self, centre: tuple[float, float, float] | np.ndarray) -> float:
        """Gap (m) between the sphere at ``centre`` and the nearest box; negative when they overlap."""
        d = np.asarray(centre, dtype=float) - self._centers
        c, s = self._cos, self._sin
        local = np.stack((c * d[:, 0] + s * d[:, 1], c * d[:, 1] - s * d[:, 0], d[:, 2]), axis=1)
        q = np.abs(local) - self._halves
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return float((outside + inside).min()) - self.radius
