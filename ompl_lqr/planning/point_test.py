"""The planner's point test of STATIC keep-outs, compiled once: every ellipsoid in one expression,
every box mesh in one expression.

``KeepOuts.is_free`` is the rule (scene/clearance.py): a base position is free when it lies outside
every inflated ellipsoid ((p - c)' P (p - c) >= 1) and the robot ball there touches no mesh (for a
box: its closed-form signed distance > radius). Going through the scene objects costs a few dozen
small numpy calls per query, one loop step per mesh; the planner queries thousands of times per
second, so :func:`compile_point_test` stacks the same data once and tests all keep-outs of a batch of
points in a handful of calls. It applies to static ellipsoids and box meshes only (the common
case); anything else (moving keep-outs, hull meshes, other checkers) returns None and the caller
keeps the scene's own test. tests/test_point_test.py checks it against ``KeepOuts.is_free``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..scene.ellipsoid import EllipsoidSet
from ..scene.keepouts import KeepOuts


class StaticPointTest:
    """Free test of points (N, 3) against static ellipsoids (centres (M, 3), forms (M, 3, 3),
    smallest semi-axes (M,)) and boxes (centres (B, 3), rotations (B, 3, 3), half sizes (B, 3))
    grown by ``radius``; :meth:`clearance` is the matching signed clearance."""

    def __init__(self, centers, forms, semi_min, box_centers, box_rotations, box_halves, radius: float):
        self.centers, self.forms = np.asarray(centers, float), np.asarray(forms, float)
        self.semi_min = np.asarray(semi_min, float)
        self.box_centers, self.box_rotations = np.asarray(box_centers, float), np.asarray(box_rotations, float)
        self.box_halves, self.radius = np.asarray(box_halves, float), float(radius)

    def __call__(self, P: np.ndarray) -> np.ndarray:
        """(N,) True where the points are outside every ellipsoid and farther than radius from every box."""
        free = np.ones(P.shape[0], bool)
        if self.centers.shape[0]:
            d = P[:, None, :] - self.centers[None]
            free &= (np.einsum("nmi,mij,nmj->nm", d, self.forms, d) >= 1.0).all(axis=1)
        if self.box_centers.shape[0]:
            free &= (self._box_distance(P) > self.radius).all(axis=1)
        return free

    def _box_distance(self, P: np.ndarray) -> np.ndarray:
        """(N, B) signed distance of the points to each box surface (negative inside)."""
        q = np.abs(np.einsum("nbi,bij->nbj", P[:, None, :] - self.box_centers[None], self.box_rotations))
        q -= self.box_halves
        outside = np.sqrt(np.einsum("nbi,nbi->nb", np.maximum(q, 0.0), np.maximum(q, 0.0)))
        return outside + np.minimum(q.max(axis=2), 0.0)

    def clearance(self, P: np.ndarray) -> np.ndarray:
        """(N,) signed clearance [m] of the robot ball at the points: the boxes' exact distance minus
        the radius, the ellipsoids' lower bound (sqrt(q) - 1) a_min (EllipsoidSet.clearance)."""
        out = np.full(P.shape[0], np.inf)
        if self.centers.shape[0]:
            d = P[:, None, :] - self.centers[None]
            q = np.einsum("nmi,mij,nmj->nm", d, self.forms, d)
            out = np.minimum(out, ((np.sqrt(np.maximum(q, 0.0)) - 1.0) * self.semi_min).min(axis=1))
        if self.box_centers.shape[0]:
            out = np.minimum(out, self._box_distance(P).min(axis=1) - self.radius)
        return out


def compile_point_test(keepouts) -> Callable[[np.ndarray], np.ndarray] | None:
    """A :class:`StaticPointTest` equal to ``keepouts.is_free`` (t = None), or None when the
    keep-outs are not static ellipsoids and boxes (a KeepOuts or a bare EllipsoidSet)."""
    if isinstance(keepouts, EllipsoidSet):
        ells, meshes, radius = keepouts, (), 0.0
    elif isinstance(keepouts, KeepOuts):
        ells, meshes, radius = keepouts.ellipsoids, keepouts.meshes.obstacles, keepouts.inflation.robot_radius
    else:
        return None
    if ells.has_motion or not all(m.is_box for m in meshes):
        return None
    rot = [m.transform[:3, :3] for m in meshes]
    return StaticPointTest(ells.centers, ells.P, ells.semi_axes[:, 0] if len(ells) else np.zeros(0),
                           np.array([m.transform[:3, 3] for m in meshes]).reshape(-1, 3),
                           np.array(rot).reshape(-1, 3, 3),
                           np.array([0.5 * np.asarray(m.geometry.side, float) for m in meshes]).reshape(-1, 3),
                           radius)
