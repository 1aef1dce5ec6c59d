"""Collision checking of planned states and motions against a scene's keep-outs, for OMPL.

The robot is a ball around its base centre; the keep-outs (``ompl_lqr.scene.KeepOuts`` or any
object with ``is_free(points (N, 3), t=None) -> (N,) bool`` and ``smallest_length()`` or
``smallest_semi_axis()``) are already grown by that ball, so a check is a point test on the base
position (the rule, its sampling step and its segment sampler are ``ompl_lqr/scene/clearance.py``'s).
Motions are checked at a resolution finer than the smallest keep-out length: the paper's
tunnelling warning (a step longer than an obstacle can jump over it). Every check of a motion or
trajectory is one vectorised ``is_free`` call over all interpolated points.

* :class:`PositionChecker`: the numpy checker (states, motions, batches of trajectories).
* :class:`ValidityChecker` (``ob.StateValidityChecker``) and :class:`MotionValidator`
  (``ob.MotionValidator``): the same checks for OMPL; :func:`install` sets both on a
  SpaceInformation. These checks know no time: moving keep-outs are seen where they are at the
  checker's ``start_time`` (the problem's t0; LQR-RRT*'s time-aware edge checks are
  :mod:`.timing`'s, and its root arrives at that time).
"""
from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from ..validation import as_array
from ..errors import InputError
from ..scene.clearance import (is_moving, points_clearance, points_free, sampling_step, segment_samples,
                              smallest_length)
from . import kernels
from .point_test import compile_point_test


class PositionChecker:
    """Point, motion and trajectory checks of planned states on their position coordinates.

    ``position_indices``: where the base position sits in a planned state (fewer than 3 indices
    are padded with ``pad`` for the missing axes, e.g. a planar system at z = 0).
    ``workspace``: (low (3,), high (3,)) the position must stay in (None: no box).
    ``resolution``: motion-check step [m]; default ``fraction`` x the smallest keep-out length
    (never above ``max_resolution``).
    ``start_time``: the problem's clock at the start [s]: these time-free checks see moving
    keep-outs where they are then (static keep-outs: no time at all), and LQR-RRT*'s root arrives then.
    """

    def __init__(self, keepouts, position_indices=(0, 1, 2), workspace=None, resolution: float | None = None,
                 fraction: float = 0.5, max_resolution: float = 0.1, pad=(0.0, 0.0, 0.0), start_time: float = 0.0):
        self.keepouts = keepouts
        self.start_time = float(as_array(start_time, "start_time", ()))
        # the time the time-free checks query moving keep-outs at (None: nothing moves, no time at all)
        self.snapshot = self.start_time if keepouts is not None and is_moving(keepouts) else None
        self.position_indices = np.asarray(position_indices, dtype=int)
        if not 1 <= self.position_indices.size <= 3:
            raise InputError("position_indices", position_indices, "need 1 to 3 indices")
        self.pad = np.asarray(pad, float)
        if workspace is None:
            self.low, self.high = np.full(3, -np.inf), np.full(3, np.inf)
        else:
            self.low = as_array(workspace[0], "workspace.low", (3,))
            self.high = as_array(workspace[1], "workspace.high", (3,))
        smallest = smallest_length(keepouts) if keepouts is not None else math.inf
        if resolution is None:
            resolution = sampling_step(keepouts, fraction, at_most=max_resolution)
        if not (np.isfinite(resolution) and resolution > 0):
            raise InputError("resolution", resolution, "must be a positive length in metres")
        if resolution >= smallest:
            raise InputError("resolution", resolution,
                             f"must be finer than the smallest keep-out length {smallest:g} m (tunnelling)")
        self.resolution = float(resolution)
        self.smallest = smallest
        self.point_checks = 0
        self._point_test = compile_point_test(keepouts)   # static ellipsoids/boxes: one compiled test
        self._open_box = not (np.isfinite(self.low).all() and np.isfinite(self.high).all())

    # ------------------------------------------------------------------ points
    def positions(self, X) -> np.ndarray:
        """(..., 3) base positions of planned states (..., d)."""
        X = np.asarray(X, float)
        out = np.broadcast_to(self.pad, X.shape[:-1] + (3,)).copy()
        out[..., : self.position_indices.size] = X[..., self.position_indices]
        return out

    def points_free(self, P) -> np.ndarray:
        """(N,) True where positions (N, 3) are inside the workspace and clear of every keep-out."""
        P = np.asarray(P, float).reshape(-1, 3)
        ok = self._inside(P)
        if ok.all():
            return self._clear(P)
        if ok.any():
            ok[ok] = self._clear(P[ok])
        return ok

    def _clear(self, P) -> np.ndarray:
        """(N,) the keep-out test of positions known to be inside the workspace."""
        self.point_checks += P.shape[0]
        if self.keepouts is None:
            return np.ones(P.shape[0], bool)
        if self._point_test is not None:         # static ellipsoids and boxes: the compiled test
            return self._point_test(P)
        return points_free(self.keepouts, P, self.snapshot)

    def states_free(self, X) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        return self.points_free(self.positions(X))

    # ------------------------------------------------------------------ motions
    def segments_free(self, A, B) -> np.ndarray:
        """(S,) for S straight position segments A[i] -> B[i] (each (S, 3)), end points included,
        sampled every ``resolution`` metres (or finer), all in one checker call."""
        A = np.asarray(A, float).reshape(-1, 3)
        B = np.asarray(B, float).reshape(-1, 3)
        if A.shape[0] == 0:
            return np.ones(0, bool)
        # Segments with an end point outside the workspace (or not finite) are not free: only
        # the others are interpolated (so a diverged rollout cannot ask for billions of points).
        inside = self._inside(A) & self._inside(B)
        out = np.zeros(A.shape[0], bool)
        if not inside.any():
            return out
        pts = segment_samples(A[inside], B[inside], self.resolution)   # inside the (convex) box too
        out[inside] = self._clear(pts.reshape(-1, 3)).reshape(pts.shape[:2]).all(axis=1)
        return out

    def _inside(self, P) -> np.ndarray:
        """(N,) inside the workspace box (NaN fails every comparison; a box with infinite faces
        also needs the finite test)."""
        ok = ((P >= self.low) & (P <= self.high)).all(axis=1)
        return ok & np.isfinite(P).all(axis=1) if self._open_box else ok

    def motion_free(self, a, b) -> bool:
        """The straight motion between two planned states."""
        pa, pb = self.positions(np.asarray(a, float)), self.positions(np.asarray(b, float))
        return bool(self.segments_free(pa[None], pb[None])[0])

    def first_collision(self, states) -> np.ndarray:
        """For trajectories (m, N+1, d) (or one (N+1, d)): per trajectory the index of the first
        segment k (states k -> k+1) that collides, N if none; a colliding start gives -1.
        Each state is tested once; segments longer than ``resolution`` also at interior points
        (the same fractions for all, as :meth:`segments_free`), only where both ends are free."""
        X = np.asarray(states, float)
        single = X.ndim == 2
        X = X[None] if single else X
        if kernels.ENABLED and self._point_test is not None:   # the same test compiled in one pass
            out = self._first_collision_compiled(X)
            return out[0] if single else out
        m, n1 = X.shape[:2]
        P = self.positions(X)
        ok = self.points_free(P.reshape(-1, 3)).reshape(m, n1)
        if n1 == 1:
            out = np.where(ok[:, 0], 0, -1)
            return out[0] if single else out
        seg = ok[:, :-1] & ok[:, 1:]
        if seg.any():
            A = P[:, :-1][seg]
            D = P[:, 1:][seg] - A
            pieces = int(math.ceil(float(np.sqrt((D * D).sum(axis=1)).max()) / self.resolution))
            if pieces > 1:   # interior samples of the segments whose ends are free (inside the box too)
                s = np.linspace(0.0, 1.0, pieces + 1)[1:-1]
                inner = A[:, None, :] + D[:, None, :] * s[None, :, None]
                seg[seg] = self._clear(inner.reshape(-1, 3)).reshape(A.shape[0], -1).all(axis=1)
        first = np.where(seg.all(axis=1), n1 - 1, np.argmin(seg, axis=1))
        out = np.where(ok[:, 0], first, -1)
        return out[0] if single else out

    def _first_collision_compiled(self, X: np.ndarray) -> np.ndarray:
        """:meth:`first_collision` by :func:`.kernels.first_collision` (static ellipsoids and boxes;
        the interior tests stop at a trajectory's first collision)."""
        t = self._point_test
        out = np.empty(X.shape[0], np.int64)
        self.point_checks += kernels.first_collision(X, self.position_indices, self.pad, self.low, self.high,
                                                     self._open_box, t._L, t._cL, t._R, t._cR, t.box_halves,
                                                     t.radius * t.radius, self.resolution, out)
        return out

    def trajectories_free(self, states) -> np.ndarray:
        """(m,) True where the whole trajectory (m, N+1, d) is collision-free."""
        X = np.asarray(states, float)
        return self.first_collision(X) == X.shape[-2] - 1


class ValidityChecker(ob.StateValidityChecker):
    """OMPL state validity: the base position (robot ball) is inside the workspace and free."""

    def __init__(self, si, space, checker: PositionChecker):
        super().__init__(si)
        self.space, self.checker = space, checker

    def isValid(self, state) -> bool:
        return bool(self.checker.states_free(self.space.to_numpy(state)[None])[0])

    def clearance(self, state) -> float:
        if getattr(self.checker.keepouts, "clearance", None) is None:
            return 0.0       # OMPL's default when the keep-outs cannot tell a distance
        return float(points_clearance(self.checker.keepouts, self.checker.positions(self.space.to_numpy(state)),
                                      self.checker.snapshot)[0])


class MotionValidator(ob.MotionValidator):
    """OMPL motion check of the straight segment s1 -> s2 at the checker's resolution (finer than
    the smallest keep-out), all interpolated points in one call. The 3-argument C++ overload calls
    this one and never fills ``lastValid`` (docs/planning.md, 'OMPL 2.0.1 from Python')."""

    def __init__(self, si, space, checker: PositionChecker):
        super().__init__(si)
        self.space, self.checker = space, checker
        self.calls = 0

    def checkMotion(self, s1, s2) -> bool:
        self.calls += 1
        return self.checker.motion_free(self.space.to_numpy(s1), self.space.to_numpy(s2))


def install(si, space, checker: PositionChecker):
    """Set our validity checker and motion validator on ``si``; returns both (keep them alive)."""
    vc, mv = ValidityChecker(si, space, checker), MotionValidator(si, space, checker)
    si.setStateValidityChecker(vc)
    si.setMotionValidator(mv)
    si.setStateValidityCheckingResolution(min(1.0, checker.resolution / max(space.ompl_space().getMaximumExtent(), 1e-9)))
    return vc, mv
