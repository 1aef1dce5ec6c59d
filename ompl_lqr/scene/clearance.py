"""Clearance of points, straight segments and balls against a scene's keep-outs: the one collision
and clearance rule that the planner's checker, the smoothers, re-timing and the mission's acceptance
check all call.

The rule:

* **Points.** The robot is a ball about its base centre. A scene's :class:`KeepOuts` holds its
  ellipsoids already grown by that ball, so a base position is free when it lies outside every
  inflated ellipsoid and the ball placed there touches no mesh (:func:`points_free`,
  :func:`point_profiles`). A bare :class:`EllipsoidSet` is read as ellipsoids that are already grown.
* **Straight segments** are sampled at a step finer than the keep-outs' smallest characteristic
  length (:func:`sampling_step`: the paper's tunnelling warning, since a longer step can jump over
  an obstacle). Against ellipsoids they are also tested exactly, in closed form (:func:`segment_values`),
  so a graze thinner than the step is still caught.
* **Balls** of other bodies (the arm's covering spheres, a carried part) are tested against the
  parts' physical ellipsoids, scaled by the safety factor and grown by the ball (an outer bound, so
  the reported clearance is a lower bound), and against meshes by the exact FCL distance of the ball
  (:func:`ball_profiles`).
* **Time.** Moving keep-outs are queried at one time per point. A path without times is checked
  against the keep-outs where they are at t = 0 (:func:`snapshot_time`). A point moving along a
  segment in time, or holding still from a time on, is checked against moving ellipsoids in closed
  form by :mod:`.moving` (``moving_segment_values``, ``hold_values``, ``split_moving``).

Densifying polylines (with their times, if given) is :func:`densify_polyline` / :func:`subdivide`.
The clearances along a densified path become one :class:`ClearanceReport`: the minimum per body and
keep-out, the sample where the overall minimum occurs, and the sampling step. The shape classes
(``ellipsoid.py``, ``mesh.py``, ``keepouts.py``) answer the queries, and this module combines them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .ellipsoid import EllipsoidSet
from .keepouts import KeepOuts
from .mesh import MeshKeepOuts
from .moving import relative_segment_min, subset

Array = np.ndarray

FRACTION = 0.25        # sample finer than a quarter of the smallest keep-out length (tunnelling)
FALLBACK_STEP = 0.05   # [m] the sampling step when there is no keep-out to take it from


# ---------------------------------------------------------------------------- keep-out properties
def smallest_length(keepouts) -> float:
    """The keep-outs' smallest characteristic length (inf when there are no obstacles)."""
    for name in ("smallest_length", "smallest_semi_axis"):
        fn = getattr(keepouts, name, None)
        if fn is not None:
            return float(fn())
    raise InputError("keepouts", type(keepouts).__name__, "needs smallest_length() or smallest_semi_axis()")


def is_moving(keepouts) -> bool:
    """True when some keep-out moves (an EllipsoidSet, or a KeepOuts through its ellipsoids)."""
    return bool(getattr(getattr(keepouts, "ellipsoids", keepouts), "has_motion", False))


def snapshot_time(keepouts) -> float | None:
    """The time at which a path without times is checked: t = 0 (where moving keep-outs start), or
    None for static keep-outs."""
    return 0.0 if is_moving(keepouts) else None


def sampling_step(keepouts, fraction: float = FRACTION, at_most: float | None = None,
                  fallback: float = FALLBACK_STEP) -> float:
    """``fraction`` x the smallest keep-out length, capped at ``at_most``; ``fallback`` when that
    is not finite (no keep-outs and no cap)."""
    step = fraction * smallest_length(keepouts) if keepouts is not None else math.inf
    if at_most is not None:
        step = min(step, float(at_most))
    return float(step) if math.isfinite(step) else float(fallback)


def ellipsoids_of(keepouts, margin: float = 0.0) -> EllipsoidSet:
    """The ellipsoids of ``keepouts`` (a KeepOuts' inflated ones, a bare set as it is, none for
    None), grown by a further ``margin`` [m]."""
    ells = getattr(keepouts, "ellipsoids", keepouts)
    if ells is None:
        return EllipsoidSet.empty()
    return ells.inflated(float(margin)) if margin > 0 and len(ells) else ells


# ---------------------------------------------------------------------------- densifying
def subdivide(rows, pieces, times=None):
    """``rows`` (N, d) with ``pieces[i] - 1`` linearly interpolated rows inserted into segment i
    (``pieces`` (N-1,) >= 1). The vertices are kept exactly. With ``times`` (N,), returns
    (rows, times) with the times interpolated the same way."""
    R = np.asarray(rows, float)
    T = None if times is None else np.asarray(times, float)
    if len(R) < 2:
        return R.copy() if T is None else (R.copy(), T.copy())
    n = np.asarray(pieces, int)
    if n.shape != (len(R) - 1,) or np.any(n < 1):
        raise InputError("pieces", n.tolist(), f"need {len(R) - 1} counts >= 1, one per segment")
    seg = np.repeat(np.arange(len(R) - 1), n)
    frac = (np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    dense = np.vstack([R[seg] + frac[:, None] * (R[seg + 1] - R[seg]), R[-1:]])
    if T is None:
        return dense
    return dense, np.concatenate([T[seg] + frac * (T[seg + 1] - T[seg]), T[-1:]])


def densify_polyline(points, step: float, *, channels=None, times=None):
    """The polyline ``points`` (N, d) with rows inserted on its straight segments so that
    consecutive rows are at most ``step`` apart (Euclidean over ``channels``, all by default).
    With ``times`` (N,), returns (rows, times)."""
    if not (np.isfinite(step) and step > 0):
        raise InputError("step", step, "must be a positive distance")
    P = np.asarray(points, float)
    if len(P) < 2:
        return subdivide(P, [], times)
    sub = P if channels is None else P[:, np.asarray(channels, int)]
    pieces = np.maximum(1, np.ceil(np.linalg.norm(np.diff(sub, axis=0), axis=1) / step).astype(int))
    return subdivide(P, pieces, times)


def segment_samples(A, B, step: float) -> Array:
    """(S, n + 1, 3): every segment A[i] -> B[i] (each (S, 3)) sampled at the same n + 1 fractions,
    end points included, with n = ceil(longest / step) so no segment is sampled coarser than ``step``
    (one array for a whole batch of motions)."""
    A = np.asarray(A, float).reshape(-1, 3)
    D = np.asarray(B, float).reshape(-1, 3) - A
    longest = float(np.sqrt((D * D).sum(axis=1)).max()) if len(A) else 0.0
    n = max(1, int(math.ceil(longest / step)))
    s = np.linspace(0.0, 1.0, n + 1)
    return A[:, None, :] + D[:, None, :] * s[None, :, None]


# ---------------------------------------------------------------------------- points and segments
def points_free(keepouts, points, times=None) -> Array:
    """(N,) True where the base ball at ``points`` (N, 3) is clear of every keep-out (at ``times``,
    a scalar or one per point, when the keep-outs move)."""
    P = np.asarray(points, float).reshape(-1, 3)
    free = keepouts.is_free(P) if times is None else keepouts.is_free(P, times)
    return np.atleast_1d(np.asarray(free, bool)).reshape(-1)


def points_clearance(keepouts, points, times=None) -> Array:
    """(N,) signed clearance [m] of the base ball at ``points`` (N, 3) (+inf without keep-outs)."""
    P = np.asarray(points, float).reshape(-1, 3)
    if keepouts is None:
        return np.full(len(P), np.inf)
    c = keepouts.clearance(P) if times is None else keepouts.clearance(P, times)
    return np.atleast_1d(np.asarray(c, float)).reshape(-1)


def segment_values(ellipsoids: EllipsoidSet, A, B) -> Array:
    """(S,) the exact minimum over s in [0, 1], and over obstacles, of (x(s) - c)' P (x(s) - c) - 1
    on the straight segments x(s) = A + s (B - A) (positions (S, 3)), with moving obstacles at their
    t = 0 centres. A value >= 0 means the segment clears every ellipsoid; +inf without obstacles."""
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    if not len(ellipsoids):
        return np.full(len(A), np.inf)
    C = ellipsoids.centers_at(snapshot_time(ellipsoids), 1)[0]
    d0 = A[:, None, :] - C[None]                                 # (S, M, 3)
    return relative_segment_min(ellipsoids.P, d0, np.broadcast_to((B - A)[:, None, :], d0.shape), 1.0).min(axis=1)


def segments_clear(ellipsoids: EllipsoidSet, A, B) -> Array:
    """(S,) True where the straight segment A[i] -> B[i] clears every ellipsoid (closed form)."""
    return segment_values(ellipsoids, A, B) >= 0.0


# ---------------------------------------------------------------------------- per keep-out profiles
def point_profiles(keepouts, points, times=None) -> dict:
    """Keep-out name -> (N,) signed clearance [m] of the base ball at ``points`` (N, 3): the lower
    bound of each (inflated) ellipsoid (:meth:`EllipsoidSet.clearance`) and the exact FCL distance of
    the ball to each mesh."""
    ells, meshes, radius = _split(keepouts)
    P = np.asarray(points, float).reshape(-1, 3)
    t = times if ells.has_motion else None
    out = {name: np.atleast_1d(_single(ells, i).clearance(P, t)) for i, name in enumerate(ells.names)}
    for obstacle in meshes.obstacles:
        out[obstacle.name] = np.atleast_1d(MeshKeepOuts([obstacle]).clearance(P, radius))
    return out


def ball_profiles(keepouts: KeepOuts, centers, radii, times=None, meshes: bool = True) -> dict:
    """Keep-out name -> (N,) the smallest signed clearance [m] of balls at ``centers`` (N, K, 3)
    with ``radii`` (K,): against each part's physical ellipsoid scaled by the safety factor and
    grown by the radius (a lower bound), and, if ``meshes``, against each mesh by FCL ball distance."""
    if not isinstance(keepouts, KeepOuts):
        raise InputError("keepouts", type(keepouts).__name__, "ball tests need a scene's KeepOuts (physical parts)")
    C = np.asarray(centers, float)
    r = np.asarray(radii, float).reshape(-1)
    n = C.shape[0]
    scaled = keepouts.physical.scaled(keepouts.inflation.safety_factor)
    grown_by = {float(radius): scaled.inflated(float(radius)) for radius in np.unique(r)}
    t = None if times is None or not scaled.has_motion else np.broadcast_to(np.asarray(times, float), (n,))
    out = {}
    for i, name in enumerate(keepouts.physical.names):
        best = np.full(n, np.inf)
        for radius, grown in grown_by.items():
            group = C[:, r == radius]                            # (N, Kr, 3)
            tt = None if t is None else np.repeat(t, group.shape[1])
            c = np.atleast_1d(_single(grown, i).clearance(group.reshape(-1, 3), tt)).reshape(n, -1)
            best = np.minimum(best, c.min(axis=1))
        out[name] = best
    if meshes:
        for obstacle in keepouts.meshes.obstacles:
            one = MeshKeepOuts([obstacle])
            best = np.full(n, np.inf)
            for k, radius in enumerate(r):
                best = np.minimum(best, one.clearance(C[:, k].reshape(-1, 3), float(radius)))
            out[obstacle.name] = best
    return out


def robot_mesh_profiles(keepouts, geometry, placements) -> dict:
    """Mesh name -> (N,) exact FCL clearance [m] of the robot's collision ``geometry`` (a
    RobotGeometry) placed at each of the N link ``placements`` (``RobotModel.body_placements``)."""
    _, meshes, _ = _split(keepouts)
    out = {}
    for obstacle in meshes.obstacles:
        one = MeshKeepOuts([obstacle])
        out[obstacle.name] = np.array([one.robot_clearance(geometry, pl) for pl in placements], float)
    return out


def _split(keepouts) -> tuple[EllipsoidSet, MeshKeepOuts, float]:
    """(ellipsoids for the base centre, meshes, the ball radius the meshes are tested with)."""
    if keepouts is None:
        return EllipsoidSet.empty(), MeshKeepOuts(), 0.0
    if isinstance(keepouts, KeepOuts):
        return keepouts.ellipsoids, keepouts.meshes, keepouts.inflation.robot_radius
    if isinstance(keepouts, EllipsoidSet):
        return keepouts, MeshKeepOuts(), 0.0
    raise InputError("keepouts", type(keepouts).__name__, "expected a scene's KeepOuts or an EllipsoidSet")


def _single(ells: EllipsoidSet, i: int) -> EllipsoidSet:
    return subset(ells, np.arange(len(ells)) == i)


# ---------------------------------------------------------------------------- the report
BODIES = ("base", "arm", "part")   # what a report can hold: the base ball, the arm links, a carried part


@dataclass(frozen=True)
class ClearanceReport:
    """The minimum signed clearance [m] per checked body and keep-out along a densely sampled path.

    ``per_body``: body (``base``: the planners' ball about the base centre; the mission also checks
    ``arm`` and the carried ``part``) -> {keep-out name -> minimum clearance}. ``samples``: the
    points (or states) checked. ``resolution``: the sampling step [m] (nan: nothing was sampled).
    ``worst_index``: the sample at the overall minimum (-1 without keep-outs). A positive clearance
    means that the body never touched that keep-out.
    """

    per_body: dict
    samples: int
    resolution: float = float("nan")
    worst_index: int = -1

    @classmethod
    def from_profiles(cls, profiles: dict, samples: int, resolution: float) -> "ClearanceReport":
        """From body -> {keep-out -> (samples,) clearances}."""
        per_body, worst, worst_index = {}, np.inf, -1
        for body, per in profiles.items():
            per_body[body] = {}
            for name, values in per.items():
                if not len(values):
                    per_body[body][name] = float("inf")
                    continue
                k = int(np.argmin(values))
                per_body[body][name] = float(values[k])
                if values[k] < worst:
                    worst, worst_index = float(values[k]), k
        return cls(per_body, int(samples), float(resolution), worst_index)

    @property
    def per_keepout(self) -> dict:
        """Keep-out -> the minimum over the bodies."""
        out: dict = {}
        for per in self.per_body.values():
            for name, value in per.items():
                out[name] = min(out.get(name, np.inf), value)
        return out

    def body_minimum(self, body: str) -> float:
        return min(self.per_body.get(body, {}).values(), default=float("inf"))

    @property
    def minimum(self) -> float:
        return min((self.body_minimum(b) for b in self.per_body), default=float("inf"))

    @property
    def closest(self) -> str | None:
        per = self.per_keepout
        return min(per, key=per.get) if per else None

    @property
    def closest_body(self) -> str | None:
        bodies = [b for b in self.per_body if self.per_body[b]]
        return min(bodies, key=self.body_minimum) if bodies else None

    @property
    def ok(self) -> bool:
        """Every body cleared every keep-out (the minimum clearance is positive)."""
        return self.minimum > 0.0

    def as_dict(self) -> dict:
        d = {"min_clearance_m": _finite(self.minimum), "closest_keepout": self.closest,
             "closest_body": self.closest_body, "clear": self.ok, "samples": self.samples,
             "resolution_m": _finite(self.resolution), "worst_sample": self.worst_index,
             "per_keepout_m": {k: _finite(v) for k, v in self.per_keepout.items()}}
        for body in BODIES:
            d[f"{body}_m"] = _finite(self.body_minimum(body)) if body in self.per_body else None
        d["per_body_m"] = {b: {k: _finite(v) for k, v in per.items()} for b, per in self.per_body.items()}
        return d


def polyline_clearance(points, keepouts, times=None, resolution: float | None = None) -> ClearanceReport:
    """The base ball's clearance along the polyline of positions ``points`` (N, 3), densified at
    ``resolution`` (default :func:`sampling_step`); ``times`` (N,) for moving keep-outs (without them,
    the keep-outs are taken at t = 0)."""
    P = np.asarray(points, float).reshape(-1, 3)
    if keepouts is None:
        return ClearanceReport({}, len(P))
    step = sampling_step(keepouts) if resolution is None else float(resolution)
    if times is None or not is_moving(keepouts):
        dense, t = densify_polyline(P, step), snapshot_time(keepouts)
    else:
        dense, t = densify_polyline(P, step, times=times)
    return ClearanceReport.from_profiles({"base": point_profiles(keepouts, dense, t)}, len(dense), step)


def _finite(value: float):
    return float(value) if np.isfinite(value) else None
