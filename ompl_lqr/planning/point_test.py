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
        centers, forms = np.asarray(centers, float).reshape(-1, 3), np.asarray(forms, float).reshape(-1, 3, 3)
        self.semi_min = np.asarray(semi_min, float)
        self.m = centers.shape[0]
        # (p - c)' P (p - c) = |p L - c L|^2 with P = L L': all ellipsoids in one (N, 3) @ (3, 3M) product
        L = np.linalg.cholesky(forms) if self.m else np.zeros((0, 3, 3))
        self._L = np.concatenate(list(L), axis=1) if self.m else np.zeros((3, 0))
        self._cL = np.einsum("mi,mij->mj", centers, L).reshape(-1)
        R = np.asarray(box_rotations, float).reshape(-1, 3, 3)
        self.b = R.shape[0]
        # box frame coordinates (p - c) R = p R - c R: all boxes in one (N, 3) @ (3, 3B) product
        self._R = np.concatenate(list(R), axis=1) if self.b else np.zeros((3, 0))
        self._cR = np.einsum("bi,bij->bj", np.asarray(box_centers, float).reshape(-1, 3), R).reshape(-1)
        self.box_halves, self.radius = np.asarray(box_halves, float).reshape(-1, 3), float(radius)

    def _ellipsoid_values(self, P: np.ndarray) -> np.ndarray:
        """(N, M) (p - c)' P (p - c) per ellipsoid (>= 1: outside)."""
        Y = (P @ self._L - self._cL).reshape(P.shape[0], self.m, 3)
        y0, y1, y2 = Y[..., 0], Y[..., 1], Y[..., 2]      # sums over a length-3 axis as elementwise ops
        return y0 * y0 + y1 * y1 + y2 * y2

    def _box_excess(self, P: np.ndarray):
        """(q, outside^2), each (N, B) / (N, B, 3): per box the distances past the half sizes along
        the box axes and the squared distance outside the box (0 inside)."""
        q = np.abs(P @ self._R - self._cR).reshape(P.shape[0], self.b, 3) - self.box_halves
        m = np.maximum(q, 0.0)
        m0, m1, m2 = m[..., 0], m[..., 1], m[..., 2]
        return q, m0 * m0 + m1 * m1 + m2 * m2

    def __call__(self, P: np.ndarray) -> np.ndarray:
        """(N,) True where the points are outside every ellipsoid and farther than radius from every box
        (a ball of radius r > 0 clears a box iff the point is outside it by more than r)."""
        free = (self._ellipsoid_values(P) >= 1.0).all(axis=1) if self.m else None
        if self.b:
            boxes = (self._box_excess(P)[1] > self.radius * self.radius).all(axis=1)
            free = boxes if free is None else free & boxes
        return np.ones(P.shape[0], bool) if free is None else free

    def _box_distance(self, P: np.ndarray) -> np.ndarray:
        """(N, B) signed distance of the points to each box surface (negative inside)."""
        q, out2 = self._box_excess(P)
        inside = np.minimum(np.maximum(np.maximum(q[..., 0], q[..., 1]), q[..., 2]), 0.0)
        return np.sqrt(out2) + inside

    def clearance(self, P: np.ndarray) -> np.ndarray:
        """(N,) signed clearance [m] of the robot ball at the points: the boxes' exact distance minus
        the radius, the ellipsoids' lower bound (sqrt(q) - 1) a_min (EllipsoidSet.clearance)."""
        out = np.full(P.shape[0], np.inf)
        if self.m:
            q = self._ellipsoid_values(P)
            out = np.minimum(out, ((np.sqrt(q) - 1.0) * self.semi_min).min(axis=1))
        if self.b:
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
