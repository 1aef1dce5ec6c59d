"""Turn sampling of LQR-RRT*: a start->goal attitude change spread along the leg.

Connections are torque-limited, so a large turn must happen a little per edge. When the start and
goal attitudes differ by more than the sampling band, a share of the samples (the planner's
``interpolated_attitude``) takes the start->goal attitude interpolated at the sample position's
progress along the start->goal segment, +- the band: nodes near the goal are then near its
attitude and the connections can reach it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Turn:
    """Start/goal positions ``p0``, ``p1`` and attitudes ``a0``, ``a1`` of a leg that turns."""

    p0: np.ndarray
    p1: np.ndarray
    a0: np.ndarray
    a1: np.ndarray

    @classmethod
    def between(cls, start, goal, attitude, position, band, share) -> "Turn | None":
        """The turn from ``start`` to ``goal`` (planned states; ``attitude``/``position``: their
        indices) when it exceeds ``band`` and ``share`` > 0, else None (the plain band covers it)."""
        if goal is None or band is None or attitude.size == 0 or share == 0:
            return None
        a0, a1 = start[attitude], goal[attitude]
        if not np.max(np.abs(a1 - a0)) > band:
            return None
        return cls(start[position].copy(), goal[position].copy(), a0.copy(), a1.copy())

    def attitude(self, x, position, band: float, rng: np.random.Generator, low, high) -> np.ndarray:
        """The interpolated attitude for sample ``x`` (+- ``band``, clipped to [low, high])."""
        d = self.p1 - self.p0
        lam = float(np.clip((x[position] - self.p0) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
        att = self.a0 + lam * (self.a1 - self.a0) + rng.uniform(-band, band, self.a0.size)
        return np.clip(att, low, high)
