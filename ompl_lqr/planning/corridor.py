"""A geometric corridor: a quick collision-free polyline of base positions from start to goal, used
to guide LQR-RRT*'s sampling through narrow passages (free-space connectivity, not dynamics).

The validity of the robot ball depends on its base position only (keep-outs are grown by its
radius), so a 3-D search answers whether and where a passage exists. :func:`find_corridor` runs a
bidirectional RRT-Connect (Kuffner & LaValle 2000) in position space with the planner's own checks
(workspace box + keep-outs, segments sampled finer than the smallest keep-out), then shortcuts the
polyline. It is seeded by a numpy Generator, so a planner seed gives the same corridor in any
process (OMPL's own planners draw from the process-wide RNG, which depends on the process's history).

:class:`Corridor` samples points near the polyline (uniform in arc length, Gaussian spread) and
maps a position to its progress along it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError
from ..validation import as_array

PointsFree = Callable[[np.ndarray], np.ndarray]            # (N, 3) -> (N,) bool
SegmentsFree = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (S, 3), (S, 3) -> (S,) bool


@dataclass(frozen=True)
class Corridor:
    """A polyline ``points`` (K, 3) from the start to the goal position, K >= 2."""

    points: np.ndarray
    iterations: int = 0       # RRT-Connect iterations the search took

    def __post_init__(self):
        P = as_array(self.points, "corridor.points", (None, 3))
        if len(P) < 2:
            raise InputError("corridor.points", P.shape, "need at least two points")
        object.__setattr__(self, "points", P.copy())
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        object.__setattr__(self, "_cum", np.r_[0.0, np.cumsum(seg)])

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def point_at(self, s: float) -> np.ndarray:
        """The point at arc length ``s`` (clipped to [0, length])."""
        cum, P = self._cum, self.points
        s = float(np.clip(s, 0.0, cum[-1]))
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(P) - 2))
        L = cum[i + 1] - cum[i]
        w = (s - cum[i]) / L if L > 0 else 0.0
        return P[i] + w * (P[i + 1] - P[i])

    def sample(self, rng: np.random.Generator, spread: float) -> np.ndarray:
        """A point uniform in arc length along the polyline plus N(0, spread^2 I)."""
        return self.point_at(rng.uniform(0.0, self.length)) + rng.normal(0.0, spread, 3)

    def progress(self, p) -> float:
        """Arc-length fraction in [0, 1] of the polyline point nearest to ``p``."""
        P, cum = self.points, self._cum
        A, D = P[:-1], np.diff(P, axis=0)
        L2 = np.einsum("ij,ij->i", D, D)
        w = np.clip(np.einsum("ij,ij->i", np.asarray(p, float) - A, D) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        d = np.linalg.norm(A + w[:, None] * D - p, axis=1)
        i = int(np.argmin(d))
        return float((cum[i] + w[i] * np.sqrt(L2[i])) / max(self.length, 1e-12))


def find_corridor(points_free: PointsFree, segments_free: SegmentsFree, start, goal, low, high, *,
                  rng: np.random.Generator, max_iterations: int = 4000, step: float = 0.4,
                  shortcuts: int = 100, bridge: float = 0.5, bridge_length: float = 0.3,
                  stop: Callable[[], bool] | None = None) -> Corridor | None:
    """A collision-free polyline from ``start`` to ``goal`` (positions) inside the box [low, high], or
    None when ``max_iterations`` of bidirectional RRT-Connect do not connect them (module doc).
    ``step``: the extension length [m]; ``shortcuts``: random shortcut attempts on the result;
    ``bridge``: the share of iterations that aim at a bridge-test sample (Hsu et al. 2003: the free
    midpoint of two nearby points that are both in collision, i.e. a point in a narrow passage)
    with bridges of ``bridge_length`` [m] (standard deviation per axis); ``stop()`` (e.g. the
    planner's termination condition) ends the search early, returning None."""
    start, goal = as_array(start, "start", (3,)), as_array(goal, "goal", (3,))
    low, high = as_array(low, "low", (3,)), as_array(high, "high", (3,))
    if not (step > 0 and np.isfinite(step)):
        raise InputError("step", step, "must be a positive length in metres")
    if not (points_free(start[None])[0] and points_free(goal[None])[0]):
        return None
    if segments_free(start[None], goal[None])[0]:
        return Corridor(np.stack([start, goal]), 0)
    trees = [_Tree(start), _Tree(goal)]
    for it in range(1, int(max_iterations) + 1):
        if stop is not None and stop():
            return None
        a, b = trees[(it + 1) % 2], trees[it % 2]
        q = _bridge_sample(points_free, low, high, rng, bridge_length) if rng.random() < bridge else None
        q = rng.uniform(low, high) if q is None else q
        new = a.extend(q, step, segments_free)
        if new is not None and b.connect(a.X[new], step, segments_free):
            path = a.path_to(new) if a is trees[0] else b.path_to(b.n - 1)
            other = b.path_to(b.n - 1) if a is trees[0] else a.path_to(new)
            P = np.vstack([path, other[::-1]])   # start ... meeting point ... goal
            return Corridor(_shortcut(P, segments_free, rng, shortcuts), it)
    return None


def _bridge_sample(points_free: PointsFree, low, high, rng: np.random.Generator, length: float,
                   tries: int = 256) -> np.ndarray | None:
    """A free midpoint of a pair of points that are both in collision (or None in ``tries`` pairs)."""
    a = rng.uniform(low, high, size=(tries, 3))
    b = a + rng.normal(0.0, length, size=(tries, 3))
    m = 0.5 * (a + b)
    ok = np.all((b >= low) & (b <= high), axis=1)         # outside the box is not "in collision"
    for test, want in ((a, False), (b, False), (m, True)):  # each test only where the others hold
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return None
        ok[idx] = points_free(test[idx]) == want
    return m[int(np.argmax(ok))] if ok.any() else None


class _Tree:
    """One RRT-Connect tree in position space (arrays grown by doubling)."""

    def __init__(self, root):
        self.X = np.empty((256, 3))
        self.parent = np.full(256, -1, dtype=np.int64)
        self.X[0], self.n = root, 1

    def add(self, x, parent: int) -> int:
        if self.n == len(self.X):
            self.X = np.vstack([self.X, np.empty_like(self.X)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1, dtype=np.int64)])
        self.X[self.n], self.parent[self.n] = x, parent
        self.n += 1
        return self.n - 1

    def nearest(self, q) -> int:
        d = self.X[: self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def extend(self, q, step: float, segments_free: SegmentsFree) -> int | None:
        """One step from the nearest node towards q, stopped at the last free point before a collision
        (RRT-Connect's partial extension: the edge of free space, not nothing); None when not even
        a tenth of the step is free."""
        i = self.nearest(q)
        d = q - self.X[i]
        L = float(np.linalg.norm(d))
        if L == 0:
            return None
        reach = min(L, step)
        end = self.X[i] + (reach / L) * d
        if segments_free(self.X[i][None], end[None])[0]:   # the whole step is free (the usual case)
            return self.add(end, i)
        fractions = np.linspace(0.1, 1.0, 10)
        ends = self.X[i] + np.outer(fractions * (reach / L), d)
        ok = segments_free(np.repeat(self.X[i][None], len(ends), 0), ends)
        free = int(np.argmin(ok)) if not ok.all() else len(ok)
        if free == 0:
            return None
        return self.add(ends[free - 1], i)

    def connect(self, q, step: float, segments_free: SegmentsFree) -> bool:
        """Extend greedily towards q until it is reached (True) or blocked."""
        while True:
            i = self.extend(q, step, segments_free)
            if i is None:
                return False
            if np.allclose(self.X[i], q, atol=1e-12, rtol=0.0):
                return True
            if np.linalg.norm(self.X[i] - q) > np.linalg.norm(self.X[self.parent[i]] - q) - 1e-9:
                return False                     # blocked part-way: no progress

    def path_to(self, i: int) -> np.ndarray:
        chain = []
        while i >= 0:
            chain.append(self.X[i])
            i = int(self.parent[i])
        return np.array(chain[::-1])


def _shortcut(P: np.ndarray, segments_free: SegmentsFree, rng: np.random.Generator, attempts: int) -> np.ndarray:
    """Random vertex-pair shortcuts, then a greedy pass dropping vertices whose neighbours see each other."""
    P = P.copy()
    for _ in range(int(attempts)):
        if len(P) < 3:
            break
        i, j = np.sort(rng.choice(len(P), 2, replace=False))
        if j - i >= 2 and segments_free(P[i][None], P[j][None])[0]:
            P = np.vstack([P[: i + 1], P[j:]])
    k = 1
    while k < len(P) - 1:
        if segments_free(P[k - 1][None], P[k + 1][None])[0]:
            P = np.delete(P, k, axis=0)
        else:
            k += 1
    return P
