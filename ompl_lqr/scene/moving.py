"""Moving keep-outs in time: where a robot moving along a segment, or holding still, meets them.

Keep-outs move by their schedules (:class:`~.ellipsoid.Motion`: centres piecewise linear between
waypoints, standing still or extrapolated outside them). A robot at x(t) moving linearly in time
along a straight segment sees each centre move linearly between the waypoint times, so its motion
*relative to* an ellipsoid is a straight segment between those times, and the least value of
(x - c(t))' P (x - c(t)) - 1 over it is a quadratic minimised in closed form. Hence
:func:`moving_segment_values` splits each segment at the waypoint times inside it and solves every
piece exactly: nothing is sampled, so no moving keep-out can pass a point between two checks however
fast it moves (the time-sampled alternative needs steps below the keep-out's length divided by the
relative speed). :func:`hold_values` does the same for a robot that holds still from a time on
(the goal after arrival), up to the end of every schedule and along the ray an extrapolated one
keeps moving on. :func:`split_moving` separates what a time-free check may answer (meshes, static
ellipsoids) from what needs times. Checked by tests/test_moving.py against dense-time brute force.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from .ellipsoid import EllipsoidSet
from .keepouts import KeepOuts

Array = np.ndarray


def split_moving(keepouts) -> tuple[object, EllipsoidSet]:
    """(the static keep-outs, the moving ellipsoids) of a scene's KeepOuts (meshes stay static) or
    a bare EllipsoidSet: the part a time-free check may answer, and the part that needs times."""
    ells = getattr(keepouts, "ellipsoids", keepouts)
    moving = np.array([m is not None for m in ells.motions], bool)
    if isinstance(keepouts, KeepOuts):
        static = KeepOuts(subset(keepouts.physical, ~moving), subset(ells, ~moving), keepouts.meshes,
                          keepouts.inflation)
    else:
        static = subset(ells, ~moving)
    return static, subset(ells, moving)


def subset(ells: EllipsoidSet, keep: Array) -> EllipsoidSet:
    """The ellipsoids (with their names and schedules) where ``keep`` (M,) is True."""
    idx = np.flatnonzero(keep)
    if not idx.size:
        return EllipsoidSet.empty()
    return EllipsoidSet(ells.centers[idx], ells.P[idx], tuple(ells.names[i] for i in idx),
                        tuple(ells.motions[i] for i in idx))


def relative_segment_min(P: Array, d0: Array, d: Array, s_max: float) -> Array:
    """(S, M) min over s in [0, s_max] of (d0 + s d)' P (d0 + s d) - 1 for offsets d0, d (S, M, 3)
    from each ellipsoid's centre (P (M, 3, 3)); ``s_max`` may be inf (a ray)."""
    Pd = np.einsum("mij,nmj->nmi", P, d)
    a = np.einsum("nmi,nmi->nm", d, Pd)
    b = np.einsum("nmi,nmi->nm", d0, Pd)
    c = np.einsum("nmi,mij,nmj->nm", d0, P, d0)
    s = np.clip(np.where(a > 0, -b / np.where(a > 0, a, 1.0), 0.0), 0.0, s_max)
    return c + 2 * s * b + s * s * a - 1.0


def moving_segment_values(ellipsoids: EllipsoidSet, A, B, ta, tb) -> Array:
    """(S,) the exact minimum over obstacles of (x - c(t))' P (x - c(t)) - 1 while a point moves
    along the straight segment A[i] -> B[i] (positions (S, 3)) linearly in time from ``ta[i]`` to
    ``tb[i]`` (ta <= tb; equal times: the point at that instant). The centres move linearly
    between their schedules' waypoints, so the relative motion is straight between the waypoint
    times inside [ta, tb]: each segment is split there and every piece is solved in closed form
    (no sampling, so no moving keep-out can pass between two checks). +inf without obstacles."""
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    ta = np.broadcast_to(np.asarray(ta, float), (len(A),))
    tb = np.broadcast_to(np.asarray(tb, float), (len(A),))
    if not len(ellipsoids) or not len(A):
        return np.full(len(A), np.inf)
    span = tb - ta
    if np.any(span < 0):
        raise InputError("tb", float(span.min()), "segment end times must not precede their start times")
    bp = breakpoints(ellipsoids)
    bp = bp[(bp > ta.min()) & (bp < tb.max())]                  # only the waypoints inside this batch
    safe = np.where(span > 0, span, 1.0)
    inner = np.clip((bp[None, :] - ta[:, None]) / safe[:, None], 0.0, 1.0) * (span > 0)[:, None]
    f = np.sort(np.concatenate([np.zeros((len(A), 1)), inner, np.ones((len(A), 1))], axis=1), axis=1)
    f0, f1 = f[:, :-1].reshape(-1), f[:, 1:].reshape(-1)        # (S (K+1),) pieces, some empty
    seg = np.repeat(np.arange(len(A)), f.shape[1] - 1)
    D = B - A
    Xa, Xb = A[seg] + f0[:, None] * D[seg], A[seg] + f1[:, None] * D[seg]
    both = ellipsoids.centers_at(np.concatenate([ta[seg] + f0 * span[seg], ta[seg] + f1 * span[seg]]), 2 * len(seg))
    Ca, Cb = both[: len(seg)], both[len(seg):]                   # (pieces, M, 3) at each piece's ends
    d0 = Xa[:, None, :] - Ca
    v = relative_segment_min(ellipsoids.P, d0, (Xb[:, None, :] - Cb) - d0, 1.0).min(axis=1)
    return v.reshape(len(A), -1).min(axis=1)


def hold_values(ellipsoids: EllipsoidSet, points, t) -> Array:
    """(N,) the exact minimum over obstacles and over every time >= ``t`` of the constraint value
    of a robot holding still at ``points`` (N, 3) from ``t`` (scalar or (N,)) on: up to the last
    waypoint of every schedule in closed form (:func:`moving_segment_values`), then along the ray
    that the extrapolated schedules keep moving on (standing obstacles: the end point)."""
    P = np.asarray(points, float).reshape(-1, 3)
    t = np.broadcast_to(np.asarray(t, float), (len(P),))
    if not len(ellipsoids) or not len(P):
        return np.full(len(P), np.inf)
    end = np.maximum(t, ellipsoids.end_time())
    finite = moving_segment_values(ellipsoids, P, P, t, end)
    C1 = ellipsoids.centers_at(end, len(P))
    velocity = ellipsoids.centers_at(end + 1.0, len(P)) - C1      # per second, after the last waypoint
    ray = relative_segment_min(ellipsoids.P, P[:, None, :] - C1, -velocity, np.inf).min(axis=1)
    return np.minimum(finite, ray)


def breakpoints(ellipsoids: EllipsoidSet) -> Array:
    """Sorted waypoint times of every schedule (the times where a centre may change velocity)."""
    times = [m.times for m in ellipsoids.motions if m is not None]
    return np.unique(np.concatenate(times)) if times else np.zeros(0)
