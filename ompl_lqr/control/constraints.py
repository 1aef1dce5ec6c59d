"""The keep-out constraints of the tracking controllers: ellipsoids on the base position.

The MPCs constrain every predicted stage to h(p) = (p - c)' P (p - c) - 1 >= 0 for each inflated
ellipsoid (the paper's Eq. (ellcon)); the LTV-MPC linearises h with supporting half-spaces. A
scene's keep-outs become these constraints in :func:`~ompl_lqr.control.base.tracking_problem` (meshes
as enclosing ellipsoids); the clearance *checks* of a flown path are ``ompl_lqr/scene/clearance.py``'s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class EllipsoidConstraints:
    """The MPC's keep-out constraints h(p) = (p - c)' P (p - c) - 1 >= 0 (the paper's Eq. (ellcon))
    on the state entries ``position`` (the base centre by default), for ellipsoids ``ellipsoids``
    (an :class:`~ompl_lqr.scene.ellipsoid.EllipsoidSet`, or anything with ``values(points, t)``,
    ``centers_at(t, n)`` and ``P``). ``values`` >= 0 is free."""

    ellipsoids: object = None
    position: slice = field(default_factory=lambda: slice(0, 3))

    def __len__(self) -> int:
        return 0 if self.ellipsoids is None else len(self.ellipsoids)

    def positions(self, xs: np.ndarray) -> np.ndarray:
        return np.atleast_2d(xs)[:, self.position]

    def values(self, xs: np.ndarray, times) -> np.ndarray:
        """(N, M) constraint values of states ``xs`` (N, nx) at ``times`` (N,)."""
        xs = np.atleast_2d(xs)
        if not len(self):
            return np.zeros((xs.shape[0], 0))
        t = np.broadcast_to(np.asarray(times, dtype=float), (xs.shape[0],))
        t_arg = t if getattr(self.ellipsoids, "has_motion", False) else None
        return np.atleast_2d(self.ellipsoids.values(self.positions(xs), t_arg))

    def min_value(self, xs: np.ndarray, times) -> float:
        v = self.values(xs, times)
        return float(v.min()) if v.size else float("inf")

    def supporting_halfspaces(self, p_bar: np.ndarray, times, level: float = 0.0):
        """Half-spaces G (p - q) + h(q) >= level inside {h >= level}: the tangent of h at q, where q is
        p_bar (N, 3) where it is outside the level set, else p_bar moved radially (in the ellipsoid's
        metric) onto the level surface. Linearising at a point inside an ellipsoid gives a half-space
        cutting deep into the free set (often an infeasible QP); the radial projection is the tightest
        supporting plane in that direction.

        Returns (h(q) (N, M), G (N, M, 3), q (N, M, 3)).
        """
        p_bar = np.atleast_2d(p_bar)
        n = p_bar.shape[0]
        if not len(self):
            return np.zeros((n, 0)), np.zeros((n, 0, 3)), np.zeros((n, 0, 3))
        t = np.broadcast_to(np.asarray(times, dtype=float), (n,))
        has_motion = getattr(self.ellipsoids, "has_motion", False)
        centers = np.asarray(self.ellipsoids.centers_at(t if has_motion else None, n))
        d = p_bar[:, None, :] - centers
        quad = np.einsum("nmi,mij,nmj->nm", d, self.ellipsoids.P, d)
        inside = quad < 1.0 + level
        scale = np.where(inside, np.sqrt((1.0 + level) / np.maximum(quad, 1e-12)), 1.0)
        d = d * scale[..., None]
        Pd = np.einsum("mij,nmj->nmi", self.ellipsoids.P, d)
        h = np.einsum("nmi,nmi->nm", d, Pd) - 1.0
        return h, 2.0 * Pd, centers + d
