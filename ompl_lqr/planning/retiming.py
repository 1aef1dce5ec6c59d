"""LQR re-timing: turn a time-free (smoothed) path into a time-parameterised reference.

The paper's "LQR-RRT*, Trajectory Smoothing, and LQR": the smoothed path has no time, so each of
its waypoints in turn becomes the set-point of an infinite-horizon LQR regulator that drives the
*nonlinear* model (RK4 steps of ``system.f``, inputs clipped to the actuator limits):

    u_k = clip(ubar + K_i (x_k - r_i)),   x_{k+1} = RK4(x_k, u_k, h),

with ``r_i`` the i-th waypoint as a hover set-point (its rates zeroed) and ``K_i = dlqr`` of the
model linearised at ``(r_i, ubar)``. The set-point advances to waypoint i+1 as soon as the
configuration error ``max_j |x_j - r_i,j|`` over ``channels`` is below ``advance_tol`` (or, with a
``schedule``, at fixed times). The last waypoint is regulated until every state is within
``final_tol`` of it. The closed loop (a :class:`~ompl_lqr.control.setpoint.SetpointTracker`)
gives states, inputs and times: a :class:`Trajectory` of kind ``retimed``, with its settling time
(``planning/settling.py``).

Collision safety: LQR tracking does not guarantee avoidance (the paper says so), so the closed loop
is checked densely against the keep-outs (:func:`~ompl_lqr.scene.clearance.polyline_clearance`,
positions interpolated finer than the smallest semi-axis; moving keep-outs at the flown times); on a
violation of a *static* keep-out :func:`retime_path` retries with denser waypoints and a tighter
advance tolerance (the tracker cut a corner). A moving keep-out met on the way is a timing error that
denser waypoints do not fix (they only slow the flight down, which dodges a crossing keep-out by
luck), so it is reported, not retried (post-processing then tries its fallbacks).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..control.setpoint import SetpointTracker, hover_setpoint
from ..errors import InputError, PlanningError
from ..scene.clearance import is_moving, polyline_clearance, subdivide
from ..scene.moving import split_moving
from ..trajectory import Trajectory
from ..validation import as_array
from .settling import settling_time

Array = np.ndarray


@dataclass(frozen=True)
class RetimingOptions:
    """``advance_tol`` on the configuration ``channels``: with ``spacing`` below it the set-point runs
    ahead of the state by about ``advance_tol`` (a look-ahead that bounds corner cutting); ``final_tol`` on every state at the goal;
    ``simplify_tol``: the path is first reduced to the vertices that deviate more than this from
    the straight line through their neighbours (over ``channels``; 0 keeps every vertex), so the
    set-points do not depend on how densely the path was sampled; ``spacing``: then densified
    so consecutive set-points differ by <= spacing on the channels (None: as given); ``schedule``:
    seconds per waypoint instead of the tolerance rule; ``hold``: seconds simulated after reaching
    the goal; ``max_time`` / ``max_steps``: the simulated-time / step budget of one attempt (the
    smaller wins; exhausted -> ``status="step_budget"``, ``reached=False``); ``retries``: how often
    spacing, advance_tol and simplify_tol are multiplied by ``retry_factor`` after a keep-out violation."""

    advance_tol: float = 0.2
    final_tol: float = 1e-3
    spacing: float | None = 0.05
    schedule: float | None = None
    max_time: float = 120.0
    hold: float = 0.5
    channels: tuple[int, ...] | None = None
    settle_fraction: float = 0.02
    settle_atol: float = 0.01
    retries: int = 3
    clearance_margin: float = 0.0
    simplify_tol: float = 0.01
    max_steps: int | None = None
    retry_factor: float = 0.5

    def step_budget(self, h: float) -> int:
        n = int(np.ceil(self.max_time / h))
        return n if self.max_steps is None else min(n, int(self.max_steps))


@dataclass
class RetimingResult:
    trajectory: Trajectory
    settling_time: float
    reached: bool
    min_clearance: float
    waypoints: Array          # the set-points used (after densification), hover form
    waypoint_times: Array     # when each set-point became active
    attempts: int = 1
    status: str = "reached"   # reached | step_budget (the goal was not reached within the budget)
    steps: int = 0            # simulated steps of the returned attempt




def simplify_polyline(path: Array, tol: float, channels: Sequence[int] | None = None) -> Array:
    """Ramer-Douglas-Peucker: the vertices of ``path`` needed so that every dropped vertex lies within
    ``tol`` (Euclidean over ``channels``) of the kept polyline. End points are always kept."""
    P = np.asarray(path, float)
    if tol <= 0 or len(P) < 3:
        return P.copy()
    sub = P if channels is None else P[:, np.asarray(channels, int)]
    keep = np.zeros(len(P), bool)
    keep[[0, -1]] = True
    stack = [(0, len(P) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        d = sub[b] - sub[a]
        rel = sub[a + 1:b] - sub[a]
        L2 = float(d @ d)
        s = np.clip(rel @ d / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(rel))
        dist = np.linalg.norm(rel - s[:, None] * d, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            m = a + 1 + k
            keep[m] = True
            stack.extend([(a, m), (m, b)])
    return P[keep]


def retiming_waypoints(path: Array, options: RetimingOptions, hold: Array | None = None) -> Array:
    """The set-points re-timing tracks: hover form (:func:`hover_setpoint`), reduced to the vertices
    that matter (``simplify_tol``), densified at ``spacing``. Independent of the sampling density of
    ``path`` along its straight pieces (docs/smoothing.md)."""
    W = np.array([hover_setpoint(w, options.channels, hold) for w in np.asarray(path, float)])
    W = simplify_polyline(W, options.simplify_tol, options.channels)
    return densify(W, options.spacing, options.channels)


def densify(waypoints: Array, spacing: float | None, channels: Sequence[int] | None = None) -> Array:
    """Insert linearly interpolated points so consecutive rows differ by <= spacing on each of
    ``channels`` (the largest change over the channels, not the Euclidean distance)."""
    W = np.asarray(waypoints, float)
    if spacing is None or len(W) < 2:
        return W.copy()
    idx = slice(None) if channels is None else np.asarray(channels, int)
    pieces = np.maximum(1, np.ceil(np.max(np.abs(np.diff(W[:, idx], axis=0)), axis=1) / spacing).astype(int))
    return subdivide(W, pieces)


def track_waypoints(tracker: SetpointTracker, waypoints: Array, options: RetimingOptions,
                    x0: Array | None = None) -> tuple[Trajectory, Array, bool]:
    """The closed loop through ``waypoints`` (hover set-points): (trajectory, activation times, reached)."""
    h, ch = tracker.h, options.channels
    idx = slice(None) if ch is None else np.asarray(ch, int)
    x = np.array(waypoints[0] if x0 is None else x0, float)
    goal = waypoints[-1]
    i = min(1, len(waypoints) - 1)
    xs, us, active = [x], [], [0.0] * (i + 1)   # waypoint 0 is the start; waypoint 1 is active at t = 0
    t_switch = 0.0
    max_steps = options.step_budget(h)
    hold_steps = int(np.ceil(options.hold / h))
    reached_at = None
    for k in range(max_steps):
        t = k * h
        last = i == len(waypoints) - 1
        # advance (possibly several waypoints at once: the set-point runs ahead by ~advance_tol)
        while not last and ((t - t_switch >= options.schedule) if options.schedule else
                            np.max(np.abs(x[idx] - waypoints[i][idx])) <= options.advance_tol):
            i += 1
            t_switch = t
            active.append(t)
            last = i == len(waypoints) - 1
        if last and reached_at is None and np.max(np.abs(x - goal)) <= options.final_tol:
            reached_at = k
        if reached_at is not None and k - reached_at >= hold_steps:
            break
        x = _advance(tracker, x, tracker.control(x, waypoints[i]), t, xs, us)
    traj = _retimed(xs, us, tracker.nu, h)
    # activation times for waypoints never reached stay at the end of the run
    times = np.full(len(waypoints), traj.t[-1])
    times[: len(active)] = active
    return traj, times, reached_at is not None


def retime_path(tracker: SetpointTracker, path: Array, options: RetimingOptions = RetimingOptions(), *,
                keepouts=None, position: slice | Sequence[int] = slice(0, 3),
                x0: Array | None = None, start_time: float = 0.0) -> RetimingResult:
    """Re-time a time-free ``path`` (M, nx) of the tracker's system (module doc), flown from ``x0``
    (default: the path's first row; a moving state is flown from as it is) at ``start_time``
    (the trajectory's clock; moving keep-outs are checked at those times).

    With ``keepouts`` (an EllipsoidSet-like object) the closed loop is checked densely and re-run
    with denser waypoints / tighter tolerance while its clearance from the static keep-outs is below
    ``clearance_margin`` (a moving keep-out met on the way is reported, not retried: module doc).
    A goal not reached within the step budget gives ``status="step_budget"`` (``reached=False``).
    """
    path = as_array(path, "path", (None, tracker.nx))
    if len(path) < 1:
        raise InputError("path", path.shape, "needs at least one waypoint")
    start = path[0] if x0 is None else as_array(x0, "x0", (tracker.nx,))
    opts = options
    best = None
    fixable = split_moving(keepouts)[0] if keepouts is not None and is_moving(keepouts) else keepouts
    for attempt in range(1, options.retries + 2):
        wps = retiming_waypoints(path, opts, hold=start)
        traj, times, reached = track_waypoints(tracker, wps, opts, x0=start)
        traj.t, times = traj.t + start_time, times + start_time
        clearance = _min_clearance(traj, position, keepouts)
        static = clearance if fixable is keepouts else _min_clearance(traj, position, fixable)
        ts = settling_time(traj.t, traj.x, wps[-1], fraction=opts.settle_fraction, atol=opts.settle_atol,
                           channels=opts.channels)
        best = RetimingResult(traj, ts, reached, clearance, wps, times, attempt,
                              "reached" if reached else "step_budget", len(traj) - 1)
        if keepouts is None or static >= opts.clearance_margin:
            break
        spacing = opts.spacing if opts.spacing is not None else _max_step(path, opts.channels)
        f = opts.retry_factor
        opts = replace(opts, spacing=spacing * f, advance_tol=opts.advance_tol * f, simplify_tol=opts.simplify_tol * f)
    best.trajectory.meta.update({"settling_time": best.settling_time, "reached": best.reached,
                                 "min_clearance": best.min_clearance, "advance_tol": opts.advance_tol,
                                 "spacing": opts.spacing, "attempts": best.attempts, "status": best.status})
    return best


def track_reference(tracker: SetpointTracker, reference: Trajectory, options: RetimingOptions = RetimingOptions(),
                    *, keepouts=None, position: slice | Sequence[int] = slice(0, 3), x0: Array | None = None,
                    feedforward: bool = True) -> RetimingResult:
    """Re-time by following a time-parameterised ``reference`` (e.g. LQR-RRT*'s
    ``solution_trajectory()``: dynamically consistent edges, so its timing need not be re-discovered):
    u_k = clip(u_ref(t_k) + K (x_k - x_ref(t_k))) on the nonlinear model at the tracker's step, K of
    the reference point (cached by the tracker's gain key); after the reference ends its last state
    (hover form over ``options.channels``) is regulated until ``final_tol`` plus ``hold``, within the
    step budget. The result keeps the reference's clock (its times start at ``reference.t[0]``).
    Same result type as :func:`retime_path`; ``waypoints`` are the reference samples."""
    ref_x = as_array(reference.x, "reference.x", (None, tracker.nx))
    T = float(reference.t[-1] - reference.t[0])
    h = tracker.h
    n_ref = int(np.floor(T / h + 1e-9)) + 1
    t_ref = reference.t[0] + h * np.arange(n_ref)
    R = np.array([reference.state_at(t) for t in t_ref])
    Uff = np.array([reference.input_at(t) for t in t_ref]) if feedforward and reference.u.shape[1] == tracker.nu \
        else np.zeros((n_ref, tracker.nu))
    goal = hover_setpoint(ref_x[-1], options.channels)
    x = np.array(ref_x[0] if x0 is None else x0, float)
    xs, us = [x], []
    budget = options.step_budget(h)
    hold_steps = int(np.ceil(options.hold / h))
    reached_at = None
    for k in range(budget):
        following = k < n_ref - 1
        if not following and reached_at is None and np.max(np.abs(x - goal)) <= options.final_tol:
            reached_at = k
        if reached_at is not None and k - reached_at >= hold_steps:
            break
        u = tracker.control(x, R[k], u_ff=Uff[k]) if following else tracker.control(x, goal)
        x = _advance(tracker, x, u, k * h, xs, us)
    traj = _retimed(xs, us, tracker.nu, h, reference="trajectory")
    traj.t = traj.t + reference.t[0]      # the reference's clock (a plan from a start time)
    X = traj.x
    reached = reached_at is not None
    clearance = _min_clearance(traj, position, keepouts)
    ts = settling_time(traj.t, X, goal, fraction=options.settle_fraction, atol=options.settle_atol,
                       channels=options.channels)
    times = np.minimum(t_ref, traj.t[-1])
    traj.meta.update({"settling_time": ts, "reached": reached, "min_clearance": clearance, "attempts": 1,
                      "status": "reached" if reached else "step_budget"})
    return RetimingResult(traj, ts, reached, clearance, R, times, 1, "reached" if reached else "step_budget",
                          len(X) - 1)


def _advance(tracker: SetpointTracker, x: Array, u: Array, t: float, xs: list, us: list) -> Array:
    """One closed-loop step of the nonlinear model, logged in ``xs`` / ``us``."""
    if not np.all(np.isfinite(u)):
        raise PlanningError(f"re-timing: the LQR input became non-finite at t = {t:.3f} s")
    x = tracker.model.step(x, u)
    us.append(u)
    xs.append(x)
    return x


def _retimed(xs: list, us: list, nu: int, h: float, **meta) -> Trajectory:
    """The closed loop as a ``retimed`` Trajectory; the last row has no input (Trajectory convention)."""
    X, U = np.array(xs), np.array(us + [np.zeros(nu)])
    return Trajectory(np.arange(len(X)) * h, X, U, {"kind": "retimed", "h": h, **meta})


def _max_step(path: Array, channels) -> float:
    idx = slice(None) if channels is None else np.asarray(channels, int)
    return float(np.max(np.abs(np.diff(path[:, idx], axis=0)))) if len(path) > 1 else 1.0


def _min_clearance(traj: Trajectory, position, keepouts) -> float:
    """The closed loop's dense clearance (module doc); inf without keep-outs."""
    if keepouts is None:
        return float("inf")
    return polyline_clearance(traj.x[:, position], keepouts, traj.t).minimum


# ---------------------------------------------------------------------------- costs
def trajectory_cost(traj: Trajectory, x_goal: Array, Q: Array, R: Array) -> dict:
    """LQR cost about the goal, sum_k h (1/2 e'Qe + 1/2 u'Ru), and control effort sum_k h u'u."""
    h = np.diff(traj.t)
    e = traj.x[:-1] - np.asarray(x_goal, float)
    u = traj.u[:-1]
    stage = 0.5 * np.einsum("ki,ij,kj->k", e, Q, e) + 0.5 * np.einsum("ki,ij,kj->k", u, R, u)
    return {"lqr_cost": float(h @ stage), "control_effort": float(h @ np.einsum("ki,ki->k", u, u)),
            "duration": traj.duration}
