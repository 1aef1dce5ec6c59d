"""Ellipsoidal keep-out zones, the paper's Eq. (ellcon): a position x is free of obstacle i when

    (x - c_i(t))' P_i (x - c_i(t)) >= 1,

vectorised over N points x M obstacles (Eqs. ellconfull / ellconful2l stacked the same way).

Inflation rules (all conservative: the inflated ellipsoid contains the exact grown set):

* ``scaled(s)``: every semi-axis times ``s`` (a plain safety factor), P -> P / s^2.
* ``inflated(radius=r)``: the robot is a ball of radius r around its centre, so the centre must stay
  out of the Minkowski sum E + B(r). That sum is not an ellipsoid, and "semi-axes a_j + r" does *not*
  contain it unless E is a sphere (for a = (1, 0.01) the direction (1, 1)/sqrt(2) pokes out). We use
  the outer bound of Kurzhanski & Valyi: for shape matrices Q = P^-1 of the two sets and any p > 0,
  E(Q1) + E(Q2) is inside E((1 + 1/p) Q1 + (1 + p) Q2), because the support functions satisfy
  (h1 + h2)^2 <= (1 + 1/p) h1^2 + (1 + p) h2^2. We take the trace-minimal p = sqrt(tr Q1 / tr Q2);
  for a sphere of radius a this gives exactly radius a + r.
* ``inflated(covariance=S, k_sigma=k)``: the obstacle centre is uncertain, c ~ N(c_hat, S). Its
  k-sigma confidence ellipsoid has shape matrix k^2 S (k = 3 holds 97.1 % of a 3-D Gaussian), and the
  keep-out grows by that ellipsoid with the same outer bound. Robot radius and covariance may be
  given together (covariance first, then the ball).

Moving obstacles follow a :class:`Motion`: piecewise-linear offsets from the obstacle's ``center``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..model.rotations import rotation
from ..validation import as_array, check_symmetric_psd
from ..errors import InputError, ShapeError
from ._args import as_points, nonnegative, positive

Array = np.ndarray


def ellipsoid_matrix(semi_axes: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> Array:
    """P = R diag(1 / a^2) R' of an ellipsoid with semi-axes ``a`` along the axes of R(rpy)."""
    a = as_array(semi_axes, "semi_axes", (3,))
    if np.any(a <= 0):
        raise InputError("semi_axes", semi_axes, "semi-axes must be positive (metres)")
    R = rotation(as_array(rpy, "rpy", (3,)))   # the ellipsoid's axes in world coordinates
    return R @ np.diag(1.0 / a**2) @ R.T


@dataclass(frozen=True)
class Motion:
    """A known schedule: the centre at time t is ``center + offset(t)``, offsets piecewise linear
    between waypoints ``(times[k], offsets[k])``. Before the first and after the last waypoint the
    obstacle stands still, unless ``extrapolate`` (then the first/last segment's velocity continues).
    """

    times: Array
    offsets: Array
    extrapolate: bool = False

    def __post_init__(self):
        t = as_array(self.times, "motion.times", (None,))
        off = as_array(self.offsets, "motion.offsets", (t.size, 3))
        if t.size < 2:
            raise InputError("motion.times", self.times, "need at least two waypoints")
        if np.any(np.diff(t) <= 0):
            raise InputError("motion.times", self.times, "waypoint times must be strictly increasing")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "offsets", off)

    @classmethod
    def constant_velocity(cls, velocity: Sequence[float], t0: float = 0.0) -> "Motion":
        """c(t) = center + velocity (t - t0) for every t (standing at ``center`` at t0)."""
        v = as_array(velocity, "motion.velocity", (3,))
        return cls(np.array([t0, t0 + 1.0]), np.stack([np.zeros(3), v]), extrapolate=True)

    @property
    def end_time(self) -> float:
        return float(self.times[-1])


@dataclass(frozen=True)
class _PackedMotions:
    """The moving obstacles' schedules padded into arrays so all are evaluated in one shot."""

    index: Array            # (Mm,) obstacle indices that move
    times: Array            # (Mm, K), padded with +inf (never selected)
    offsets: Array          # (Mm, K, 3), padded with the last offset
    last_segment: Array     # (Mm,) index of each schedule's last segment
    extrapolate: Array      # (Mm,) bool

    @classmethod
    def pack(cls, motions: Sequence[Motion | None]) -> "_PackedMotions":
        idx = np.array([i for i, m in enumerate(motions) if m is not None], dtype=int)
        moving = [motions[i] for i in idx]
        k = max((m.times.size for m in moving), default=2)
        times = np.full((idx.size, k), np.inf)
        offsets = np.zeros((idx.size, k, 3))
        for row, m in enumerate(moving):  # once per construction, not per query
            times[row, : m.times.size] = m.times
            offsets[row, : m.times.size] = m.offsets
            offsets[row, m.times.size:] = m.offsets[-1]
        return cls(idx, times, offsets, np.array([m.times.size - 2 for m in moving], dtype=int),
                   np.array([m.extrapolate for m in moving], dtype=bool))

    def offsets_at(self, t: Array) -> Array:
        """(N, Mm, 3) offsets of the moving obstacles at times ``t`` (N,)."""
        tt = t[:, None, None]
        seg = np.count_nonzero(self.times[None] <= tt, axis=-1) - 1
        seg = np.clip(seg, 0, self.last_segment[None])
        rows = np.arange(self.index.size)[None]
        t0, t1 = self.times[rows, seg], self.times[rows, seg + 1]
        alpha = (t[:, None] - t0) / (t1 - t0)
        alpha = np.where(self.extrapolate[None], alpha, np.clip(alpha, 0.0, 1.0))
        o0, o1 = self.offsets[rows, seg], self.offsets[rows, seg + 1]
        return o0 + alpha[..., None] * (o1 - o0)


@dataclass(frozen=True)
class EllipsoidSet:
    """M ellipsoidal keep-outs: centres (M, 3), shape matrices P (M, 3, 3), names, optional motions.

    Immutable: :meth:`with_obstacle`, :meth:`scaled` and :meth:`inflated` return new sets, so a
    planner holding a set never sees it change under it. Query methods take points (N, 3) (or one
    point (3,), then the leading axis is dropped) and a time per point (scalar or (N,)); the time
    may be omitted only when no obstacle moves.
    """

    centers: Array
    P: Array
    names: tuple[str, ...] = ()
    motions: tuple[Motion | None, ...] = ()
    _packed: _PackedMotions = field(init=False, repr=False, compare=False)
    _semi_axes: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        P = as_array(self.P, "P", (None, 3, 3))
        m = P.shape[0]
        centers = as_array(self.centers, "centers", (m, 3)).copy()  # frozen below; never the caller's array
        P = np.stack([check_symmetric_psd(P[i], f"P[{i}]", strict=True) for i in range(m)]) if m else P.copy()
        names = tuple(self.names) or tuple(f"ellipsoid_{i}" for i in range(m))
        motions = tuple(self.motions) or (None,) * m
        if len(names) != m:
            raise ShapeError("names", self.names, f"expected {m} names, one per obstacle")
        if len(set(names)) != m:
            raise InputError("names", names, "obstacle names must be unique")
        if len(motions) != m or not all(x is None or isinstance(x, Motion) for x in motions):
            raise ShapeError("motions", self.motions, f"expected {m} entries, each a Motion or None")
        for key, value in (("centers", centers), ("P", P), ("names", names), ("motions", motions)):
            object.__setattr__(self, key, value)
        centers.flags.writeable = False
        P.flags.writeable = False
        object.__setattr__(self, "_packed", _PackedMotions.pack(motions))
        # eigvalsh is ascending in 1/a^2, so reversing gives ascending semi-axes
        object.__setattr__(self, "_semi_axes", 1.0 / np.sqrt(np.linalg.eigvalsh(P))[:, ::-1] if m else np.zeros((0, 3)))

    # ------------------------------------------------------------------ construction
    @classmethod
    def empty(cls) -> "EllipsoidSet":
        return cls(np.zeros((0, 3)), np.zeros((0, 3, 3)))

    @classmethod
    def from_semi_axes(cls, centers, semi_axes, rpy=None, names: Sequence[str] = (),
                       motions: Sequence[Motion | None] = ()) -> "EllipsoidSet":
        """Ellipsoids from semi-axes (M, 3) (or one (3,) for all) and optional roll/pitch/yaw (M, 3)."""
        c = as_array(centers, "centers", (None, 3))
        a = np.broadcast_to(as_array(semi_axes, "semi_axes"), c.shape) if c.size else np.zeros((0, 3))
        angles = np.zeros_like(c) if rpy is None else np.broadcast_to(as_array(rpy, "rpy"), c.shape)
        P = np.stack([ellipsoid_matrix(a[i], angles[i]) for i in range(len(c))]) if len(c) else np.zeros((0, 3, 3))
        return cls(c, P, tuple(names), tuple(motions))

    def with_obstacle(self, center, P, name: str | None = None, motion: Motion | None = None) -> "EllipsoidSet":
        """This set plus one ellipsoid (e.g. a part just placed during assembly)."""
        one = EllipsoidSet(as_array(center, "center", (3,))[None], as_array(P, "P", (3, 3))[None],
                           (name or f"ellipsoid_{len(self)}",), (motion,))
        return self.union(one)

    def union(self, other: "EllipsoidSet") -> "EllipsoidSet":
        return EllipsoidSet(np.concatenate([self.centers, other.centers]), np.concatenate([self.P, other.P]),
                            self.names + other.names, self.motions + other.motions)

    def scaled(self, factor: float) -> "EllipsoidSet":
        """Every semi-axis times ``factor`` (>= 1 for a safety margin)."""
        factor = positive(factor, "safety_factor")
        return EllipsoidSet(self.centers, self.P / factor**2, self.names, self.motions)

    def inflated(self, radius: float = 0.0, covariance=None, k_sigma: float = 3.0) -> "EllipsoidSet":
        """Grown by the k-sigma ellipsoid of a position ``covariance`` ((3, 3) for all or (M, 3, 3)),
        then by a ball of ``radius``: an ellipsoid that contains the exact Minkowski sums (module doc)."""
        radius = nonnegative(radius, "robot_radius")
        Q = np.linalg.inv(self.P)
        if covariance is not None:
            k = positive(k_sigma, "k_sigma")
            cov = np.broadcast_to(as_array(covariance, "covariance"), Q.shape) if len(self) else Q
            for i in range(len(self)):
                check_symmetric_psd(cov[i], f"covariance[{i}]")
            Q = _outer_minkowski(Q, k**2 * cov)
        if radius > 0:
            Q = _outer_minkowski(Q, np.broadcast_to(radius**2 * np.eye(3), Q.shape))
        P = np.linalg.inv(Q)
        return EllipsoidSet(self.centers, 0.5 * (P + np.swapaxes(P, 1, 2)), self.names, self.motions)

    # ------------------------------------------------------------------ geometry
    def __len__(self) -> int:
        return self.P.shape[0]

    @property
    def semi_axes(self) -> Array:
        """(M, 3) semi-axes of each ellipsoid in ascending order (metres)."""
        return self._semi_axes.copy()

    def smallest_semi_axis(self) -> float:
        """The smallest characteristic length: motion checks must step finer than this (paper,
        end of 'Collision Avoidance'). ``inf`` for an empty set."""
        return float(self._semi_axes[:, 0].min()) if len(self) else float("inf")

    @property
    def has_motion(self) -> bool:
        return self._packed.index.size > 0

    def end_time(self) -> float:
        """The last waypoint time of any schedule (0 for a static set)."""
        return max((m.end_time for m in self.motions if m is not None), default=0.0)

    def centers_at(self, t, n: int = 1) -> Array:
        """(N, M, 3) centres at times ``t`` (scalar, or (N,)); the static centres if ``t`` is None."""
        times = _times(t, n, self.has_motion)
        if times is None:
            return np.broadcast_to(self.centers, (n, len(self), 3))
        c = np.repeat(self.centers[None], times.size, axis=0)
        if self.has_motion:
            c[:, self._packed.index] += self._packed.offsets_at(times)
        return c

    # ------------------------------------------------------------------ queries
    def values(self, points, t=None) -> Array:
        """(N, M) constraint values (x - c)' P (x - c) - 1: >= 0 is free (the MPC's H_ineq, negated)."""
        pts, single = as_points(points)
        d = pts[:, None, :] - self.centers_at(t, len(pts))
        v = np.einsum("nmi,mij,nmj->nm", d, self.P, d) - 1.0
        return v[0] if single else v

    def min_value(self, points, t=None) -> Array | float:
        """(N,) the most violated constraint per point (+inf if there is no obstacle)."""
        v = np.atleast_2d(self.values(points, t))
        out = v.min(axis=1) if len(self) else np.full(v.shape[0], np.inf)
        return _squeeze(out, points)

    def is_free(self, points, t=None) -> Array | bool:
        """(N,) True where the point is outside (or on) every ellipsoid."""
        out = np.atleast_1d(self.min_value(points, t)) >= 0.0
        return bool(out[0]) if np.ndim(points) == 1 else out

    def clearance(self, points, t=None) -> Array | float:
        """(N,) signed clearance bound [m]: min over obstacles of (sqrt(q) - 1) * a_min, q the quadratic
        form and a_min the obstacle's smallest semi-axis. The sign is exact (negative inside). Outside
        it is a lower bound on the Euclidean distance (x lies on the boundary of the scaled ellipsoid
        sqrt(q) E, which contains E grown by (sqrt(q) - 1) a_min); inside, its magnitude is a lower
        bound on the penetration depth. The matching upper bound uses a_max instead."""
        v = np.atleast_2d(self.values(points, t))
        if not len(self):
            return _squeeze(np.full(v.shape[0], np.inf), points)
        bound = (np.sqrt(np.maximum(v + 1.0, 0.0)) - 1.0) * self._semi_axes[None, :, 0]
        return _squeeze(bound.min(axis=1), points)

    def blocking(self, point, t: float | None = None) -> list[str]:
        """Names of the obstacles that contain one ``point`` at time ``t`` (for error messages)."""
        v = self.values(as_array(point, "point", (3,)), t)
        return [self.names[i] for i in np.flatnonzero(v < 0.0)]


def _outer_minkowski(Q1: Array, Q2: Array) -> Array:
    """Shape matrices (M, 3, 3) of ellipsoids containing E(Q1) + E(Q2) (trace-minimal outer bound)."""
    tr1 = np.trace(Q1, axis1=1, axis2=2)
    tr2 = np.trace(Q2, axis1=1, axis2=2)
    grow = tr2 > 0.0
    p = np.sqrt(tr1 / np.where(grow, tr2, 1.0))[:, None, None]
    return np.where(grow[:, None, None], (1.0 + 1.0 / p) * Q1 + (1.0 + p) * Q2, Q1)


def _times(t, n: int, needed: bool) -> Array | None:
    if t is None:
        if needed:
            raise InputError("t", t, "some obstacles move: give a time (scalar or one per point)")
        return None
    arr = as_array(t, "t")
    if arr.ndim == 0:
        return np.full(n, float(arr))
    return as_array(arr, "t", (n,))



def _squeeze(out: Array, points) -> Array | float:
    return float(out[0]) if np.ndim(points) == 1 else out
