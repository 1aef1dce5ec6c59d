"""LQR re-timing: turn a time-free (smoothed) path into a time-parameterised reference.

The paper's "LQR-RRT*, Trajectory Smoothing, and LQR": the smoothed path has no time, so each of
its waypoints in turn becomes the set-point of an infinite-horizon LQR regulator that drives the
*nonlinear* model (RK4 steps of ``system.f``, inputs clipped to the actuator limits):

    u_k = clip(ubar + K_i (x_k - r_i)),   x_{k+1} = RK4(x_k, u_k, h),

with ``r_i`` the i-th waypoint as a hover set-point (its rates zeroed) and ``K_i = dlqr`` of the
model linearised at ``(r_i, ubar)``. The set-point advances to waypoint i+1 as soon as the
configuration error ``max_j |x_j - r_i,j|`` over ``channels`` is below ``advance_tol`` (or, with a
``schedule``, at fixed times). The last waypoint is regulated until every state is within
``final_tol`` of it. The closed loop gives states, inputs and times: a :class:`Trajectory` of
kind ``retimed``.

Settling time (:func:`settling_time`), the paper's 3.40 s figure of merit: the first time T after
which every monitored channel i stays inside its band around the goal for the rest of the response,

    |x_i(t) - x_goal,i| <= max(fraction * |x_goal,i - x_i(0)|, atol)   for all t >= T,

default ``fraction`` = 2 % (the usual 2 % settling time) and ``atol`` = 1 cm / 0.01 rad so that a
channel that barely moves is not held to a band of zero width. The exit crossing is located by
linear interpolation between samples. A response that never settles has T = inf.

Collision safety: LQR tracking does not guarantee avoidance (the paper says so), so the closed loop
is checked densely against the keep-outs (:func:`dense_clearance`, positions interpolated finer than
the smallest semi-axis); on a violation :func:`retime_path` retries with denser waypoints and a
tighter advance tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..validation import as_array
from ..model.discretize import DiscreteModel
from ..errors import InputError, PlanningError
from ..lqr import dlqr
from ..trajectory import Trajectory
from .validity import smallest_length

Array = np.ndarray


# ---------------------------------------------------------------------------- settling time
def settling_time(t, x, x_goal, *, x_start=None, fraction: float = 0.02, atol=0.01,
                  channels: Sequence[int] | None = None) -> float:
    """Time (from ``t[0]``) after which every channel stays within its band (module doc); inf if never."""
    t = as_array(t, "t", (None,))
    x = as_array(x, "x", (t.size, None))
    goal = as_array(x_goal, "x_goal", (x.shape[1],))
    start = x[0] if x_start is None else as_array(x_start, "x_start", (x.shape[1],))
    if not 0.0 < fraction < 1.0:
        raise InputError("fraction", fraction, "must be in (0, 1)")
    idx = np.arange(x.shape[1]) if channels is None else np.asarray(channels, dtype=int)
    err = np.abs(x[:, idx] - goal[idx])
    band = np.maximum(fraction * np.abs(goal[idx] - start[idx]), np.broadcast_to(np.asarray(atol, float), idx.shape))
    outside = err > band
    settled_at = t[0]
    for j in range(idx.size):
        out = np.flatnonzero(outside[:, j])
        if out.size == 0:
            continue
        k = out[-1]
        if k == t.size - 1:
            return float("inf")
        # linear interpolation of |e| between the last sample outside and the first inside
        e0, e1 = err[k, j], err[k + 1, j]
        w = (e0 - band[j]) / (e0 - e1) if e0 != e1 else 1.0
        settled_at = max(settled_at, t[k] + w * (t[k + 1] - t[k]))
    return float(settled_at - t[0])


# ---------------------------------------------------------------------------- LQR set-point tracker
@dataclass
class SetpointTracker:
    """Infinite-horizon LQR regulation of the nonlinear ``system`` to set-points.

    ``Q``, ``R`` default to identity; ``limits`` (an ActuatorLimits or None) clips the input;
    ``ubar(x_ref)`` is the equilibrium input at a set-point (zero by default: free flyers and double
    integrators hover with u = 0). Gains are cached per set-point; with ``gain_channels`` and
    ``gain_resolution`` the cache key is only those channels rounded to the resolution (e.g. the
    robot's attitude and joints: a free flyer's linearisation at hover does not depend on its
    position), so a densely sampled path costs a bounded number of linearisations.
    """

    system: object
    h: float = 0.05
    Q: Array | None = None
    R: Array | None = None
    limits: object | None = None
    ubar: Callable[[Array], Array] | None = None
    method: str = "series"
    gain_channels: Sequence[int] | None = None
    gain_resolution: float | None = None
    _gains: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self.model = DiscreteModel(self.system, self.h, method=self.method)
        nx, nu = self.system.nx, self.system.nu
        self.Q = np.eye(nx) if self.Q is None else as_array(self.Q, "Q", (nx, nx))
        self.R = np.eye(nu) if self.R is None else as_array(self.R, "R", (nu, nu))

    @property
    def nx(self) -> int:
        return self.system.nx

    @property
    def nu(self) -> int:
        return self.system.nu

    def equilibrium_input(self, x_ref: Array) -> Array:
        return np.zeros(self.nu) if self.ubar is None else np.asarray(self.ubar(x_ref), float)

    def gain_key(self, x_ref: Array) -> bytes:
        x = np.asarray(x_ref, float)
        if self.gain_channels is None or self.gain_resolution is None:
            return np.round(x, 9).tobytes()
        return np.round(x[list(self.gain_channels)] / self.gain_resolution).astype(np.int64).tobytes()

    def gain(self, x_ref: Array) -> Array:
        key = self.gain_key(x_ref)
        K = self._gains.get(key)
        if K is None:
            A, B = self.model.jacobians(x_ref, self.equilibrium_input(x_ref))
            K = dlqr(A, B, self.Q, self.R).K
            self._gains[key] = K
        return K

    def control(self, x: Array, x_ref: Array, K: Array | None = None) -> Array:
        K = self.gain(x_ref) if K is None else K
        u = self.equilibrium_input(x_ref) + K @ (x - x_ref)
        return self.limits.clip(u) if self.limits is not None else u

    def steer(self, x0: Array, x_target: Array, *, tol: float, max_steps: int,
              channels: Sequence[int] | None = None) -> tuple[Array, Array, bool]:
        """Closed loop from ``x0`` toward ``x_target`` until ``max |x - x_target|`` over ``channels``
        is <= ``tol``: (states (k+1, nx), inputs (k, nu), reached)."""
        idx = slice(None) if channels is None else np.asarray(channels, int)
        K = self.gain(x_target)
        xs, us = [np.asarray(x0, float)], []
        for _ in range(int(max_steps)):
            if np.max(np.abs(xs[-1][idx] - x_target[idx])) <= tol:
                return np.array(xs), np.array(us).reshape(-1, self.nu), True
            u = self.control(xs[-1], x_target, K)
            us.append(u)
            xs.append(self.model.step(xs[-1], u))
        reached = bool(np.max(np.abs(xs[-1][idx] - x_target[idx])) <= tol)
        return np.array(xs), np.array(us).reshape(-1, self.nu), reached


# ---------------------------------------------------------------------------- planned -> full state
@dataclass(frozen=True)
class PlannedStateMap:
    """The planned coordinates ``index`` of a bigger state; the others are held at ``x_fixed``.

    For the robot the planner works on the 12 base states and the arm is held
    (:meth:`robot_base`); for any other system the map is the identity (:meth:`identity`).
    Works row-wise on (M, d) arrays too.
    """

    index: Array
    x_fixed: Array

    def embed(self, s: Array) -> Array:
        s = np.asarray(s, float)
        x = np.broadcast_to(self.x_fixed, s.shape[:-1] + self.x_fixed.shape).copy()
        x[..., self.index] = s
        return x

    def project(self, x: Array) -> Array:
        return np.asarray(x, float)[..., self.index]

    @classmethod
    def identity(cls, nx: int) -> "PlannedStateMap":
        return cls(np.arange(nx), np.zeros(nx))

    @classmethod
    def robot_base(cls, robot, joints=None) -> "PlannedStateMap":
        """Base states of ``robot.layout``; arm at ``joints`` (default zero), joint rates zero."""
        x = robot.hover_state((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), joints)
        return cls(np.asarray(robot.layout.base_states), x)


# ---------------------------------------------------------------------------- re-timing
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


def hover_setpoint(x: Array, channels: Sequence[int] | None, hold: Array | None = None) -> Array:
    """The waypoint ``x`` as a hover set-point over the listed ``channels`` (None: ``x`` as is).

    The velocity half of the state (indices >= nx // 2: rates of the mechanical layout
    [coordinates, rates]) is zeroed unless listed; unlisted *coordinates* keep their value: ``hold``'s
    (the current / start state) when given, else ``x``'s own. (Earlier every unlisted channel was
    zeroed, which silently sent e.g. the arm joints to 0 when only the base channels were listed.)"""
    r = np.array(x, dtype=float)
    if channels is None:
        return r
    listed = np.zeros(r.size, bool)
    listed[list(channels)] = True
    rates = np.arange(r.size) >= r.size // 2
    r[rates & ~listed] = 0.0
    if hold is not None:
        held = ~rates & ~listed
        r[held] = np.asarray(hold, float)[held]
    return r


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
    """Insert linearly interpolated points so consecutive rows differ by <= spacing on ``channels``."""
    W = np.asarray(waypoints, float)
    if spacing is None or len(W) < 2:
        return W.copy()
    idx = slice(None) if channels is None else np.asarray(channels, int)
    rows = [W[:1]]
    for a, b in zip(W[:-1], W[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b[idx] - a[idx])) / spacing)))
        s = np.arange(1, n + 1)[:, None] / n
        rows.append(a + s * (b - a))
    return np.vstack(rows)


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
        u = tracker.control(x, waypoints[i])
        if not np.all(np.isfinite(u)):
            raise PlanningError(f"re-timing: the LQR input became non-finite at t = {t:.3f} s")
        x = tracker.model.step(x, u)
        us.append(u)
        xs.append(x)
    us.append(np.zeros(tracker.nu))  # the last row: no input after the end (Trajectory convention)
    X, U = np.array(xs), np.array(us)
    traj = Trajectory(np.arange(len(X)) * h, X, U, {"kind": "retimed", "h": h})
    # activation times for waypoints never reached stay at the end of the run
    times = np.full(len(waypoints), traj.t[-1])
    times[: len(active)] = active
    return traj, times, reached_at is not None


def retime_path(tracker: SetpointTracker, path: Array, options: RetimingOptions = RetimingOptions(), *,
                keepouts=None, position: slice | Sequence[int] = slice(0, 3),
                x0: Array | None = None) -> RetimingResult:
    """Re-time a time-free ``path`` (M, nx) of the tracker's system (module doc).

    With ``keepouts`` (an EllipsoidSet-like object) the closed loop is checked densely and re-run
    with denser waypoints / tighter tolerance while its clearance is below ``clearance_margin``.
    A goal not reached within the step budget gives ``status="step_budget"`` (``reached=False``).
    """
    path = as_array(path, "path", (None, tracker.nx))
    if len(path) < 1:
        raise InputError("path", path.shape, "needs at least one waypoint")
    start = path[0] if x0 is None else as_array(x0, "x0", (tracker.nx,))
    opts = options
    best = None
    for attempt in range(1, options.retries + 2):
        wps = retiming_waypoints(path, opts, hold=start)
        traj, times, reached = track_waypoints(tracker, wps, opts, x0=start)
        clearance = dense_clearance(traj.x[:, position], keepouts, traj.t).min_clearance if keepouts is not None else float("inf")
        ts = settling_time(traj.t, traj.x, wps[-1], fraction=opts.settle_fraction, atol=opts.settle_atol,
                           channels=opts.channels)
        best = RetimingResult(traj, ts, reached, clearance, wps, times, attempt,
                              "reached" if reached else "step_budget", len(traj) - 1)
        if clearance >= opts.clearance_margin or keepouts is None:
            break
        spacing = opts.spacing if opts.spacing is not None else _max_step(path, opts.channels)
        f = opts.retry_factor
        opts = _replace(opts, spacing=spacing * f, advance_tol=opts.advance_tol * f, simplify_tol=opts.simplify_tol * f)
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
    step budget. Same result type as :func:`retime_path`; ``waypoints`` are the reference samples."""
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
        r, uff = (R[k], Uff[k]) if following else (goal, tracker.equilibrium_input(goal))
        K = tracker.gain(r)
        u = uff + K @ (x - r)
        u = tracker.limits.clip(u) if tracker.limits is not None else u
        if not np.all(np.isfinite(u)):
            raise PlanningError(f"re-timing: the LQR input became non-finite at t = {k * h:.3f} s")
        x = tracker.model.step(x, u)
        us.append(u)
        xs.append(x)
    us.append(np.zeros(tracker.nu))
    X, U = np.array(xs), np.array(us)
    traj = Trajectory(np.arange(len(X)) * h, X, U, {"kind": "retimed", "h": h, "reference": "trajectory"})
    reached = reached_at is not None
    clearance = dense_clearance(X[:, position], keepouts, traj.t).min_clearance if keepouts is not None else float("inf")
    ts = settling_time(traj.t, X, goal, fraction=options.settle_fraction, atol=options.settle_atol,
                       channels=options.channels)
    times = np.minimum(t_ref - t_ref[0], traj.t[-1])
    traj.meta.update({"settling_time": ts, "reached": reached, "min_clearance": clearance, "attempts": 1,
                      "status": "reached" if reached else "step_budget"})
    return RetimingResult(traj, ts, reached, clearance, R, times, 1, "reached" if reached else "step_budget",
                          len(X) - 1)


def _max_step(path: Array, channels) -> float:
    idx = slice(None) if channels is None else np.asarray(channels, int)
    return float(np.max(np.abs(np.diff(path[:, idx], axis=0)))) if len(path) > 1 else 1.0


def _replace(options: RetimingOptions, **changes) -> RetimingOptions:
    from dataclasses import replace

    return replace(options, **changes)


# ---------------------------------------------------------------------------- checks and costs
@dataclass(frozen=True)
class ClearanceReport:
    min_clearance: float
    free: bool
    worst_index: int        # index into the dense points
    n_points: int
    resolution: float


def dense_points(points: Array, resolution: float, times: Array | None = None) -> tuple[Array, Array | None]:
    """Linear interpolation of a polyline of positions (N, 3) so consecutive points are <= resolution apart."""
    P = np.asarray(points, float)
    if len(P) < 2:
        return P.copy(), None if times is None else np.asarray(times, float).copy()
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    n = np.maximum(1, np.ceil(steps / resolution).astype(int))
    seg = np.repeat(np.arange(len(P) - 1), n)
    frac = np.concatenate([np.arange(k) / k for k in n])
    dense = np.vstack([P[seg] + frac[:, None] * (P[seg + 1] - P[seg]), P[-1:]])
    if times is None:
        return dense, None
    T = np.asarray(times, float)
    return dense, np.concatenate([T[seg] + frac * (T[seg + 1] - T[seg]), T[-1:]])


def dense_clearance(points: Array, keepouts, times: Array | None = None,
                    resolution: float | None = None) -> ClearanceReport:
    """Minimum signed clearance of the polyline ``points`` against ``keepouts`` at a step finer than a
    quarter of the smallest semi-axis (the paper's rule against tunnelling through thin obstacles)."""
    if keepouts is None:
        return ClearanceReport(float("inf"), True, -1, len(points), float("nan"))
    res = resolution if resolution is not None else 0.25 * smallest_length(keepouts)
    res = res if np.isfinite(res) else 0.05
    if times is None and is_moving(keepouts):
        times = np.zeros(len(points))
    dense, dt = dense_points(points, res, times)
    c = np.atleast_1d(keepouts.clearance(dense, dt))
    k = int(np.argmin(c))
    return ClearanceReport(float(c[k]), bool(c[k] >= 0.0), k, len(dense), float(res))


def is_moving(keepouts) -> bool:
    """True when some keep-out moves (an EllipsoidSet, or KeepOuts through its ellipsoids)."""
    return bool(getattr(getattr(keepouts, "ellipsoids", keepouts), "has_motion", False))


def trajectory_cost(traj: Trajectory, x_goal: Array, Q: Array, R: Array) -> dict:
    """LQR cost about the goal, sum_k h (1/2 e'Qe + 1/2 u'Ru), and control effort sum_k h u'u."""
    h = np.diff(traj.t)
    e = traj.x[:-1] - np.asarray(x_goal, float)
    u = traj.u[:-1]
    stage = 0.5 * np.einsum("ki,ij,kj->k", e, Q, e) + 0.5 * np.einsum("ki,ij,kj->k", u, R, u)
    return {"lqr_cost": float(h @ stage), "control_effort": float(h @ np.einsum("ki,ki->k", u, u)),
            "duration": traj.duration}
