"""LQR steering on an :class:`~.space.LQRSpace`: the engines LQR-RRT*'s extend and connections use.

* :func:`steer_linear`: many steers on the LINEAR closed loop about each target, from the
  precomputed quadratic forms of the target's :class:`~.local_lqr.LinearEntry` (the hot path,
  :mod:`.linear_steer`).
* :func:`steer_nonlinear`: many closed-loop rollouts u = clip(K (x - target)) on the nonlinear RK4
  model in one vectorised loop, each stopped when it reaches its target or diverges.
* :func:`steer_many` picks one by the space's ``steer_model``; :func:`steer` is one steer.
* :func:`track_nonlinear`: a chain of edges flown on the nonlinear model with each edge's controller
  (the check of a linearly planned path).

A steer's cost is the LQR stage cost sum_k 1/2 (dx_k'Q dx_k + u_k'R u_k), dx relative to the target:
for a linear system reaching the target that is exactly V_target(x_from).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.discretize import rk4_step
from ..validation import as_array
from . import fixed_time_steer, kernels, linear_steer
from .local_lqr import LocalLQR


@dataclass
class SteerBatch:
    """m closed-loop rollouts: ``states`` (m, N+1, d) (rows past ``steps[i]`` repeat the end state),
    ``controls`` (m, N, nu), ``steps`` (m,) steps taken, ``cost`` (m,), ``reached`` (m,)."""

    states: np.ndarray
    controls: np.ndarray
    steps: np.ndarray
    cost: np.ndarray
    reached: np.ndarray
    within_limits: np.ndarray | None = None   # (m,) controls inside the input limits (None: clipped)

    def feasible(self) -> np.ndarray:
        """(m,) reached and inside the input limits."""
        return self.reached if self.within_limits is None else self.reached & self.within_limits

    def trajectory(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(states (n+1, d), controls (n, nu)) of rollout ``i``."""
        n = int(self.steps[i])
        return self.states[i, : n + 1], self.controls[i, :n]

    def trajectories(self, rows) -> np.ndarray:
        """(r, N+1, d) the full state rows of ``rows``."""
        return self.states[np.asarray(rows, dtype=np.int64)]


@dataclass
class Steer:
    """One LQR steering result."""

    states: np.ndarray
    controls: np.ndarray
    cost: float
    reached: bool


# ---------------------------------------------------------------------------- the nonlinear model
def rk4(space, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """One RK4 step of length ``dt`` of the space's batched model for m rows (m, d), (m, nu)."""
    return rk4_step(space.dynamics.f_batch, X, U, space.dt)


def divergence_limit(space) -> float:
    """A rollout whose state leaves |x_i| <= this (or whose pitch nears the Euler singularity)
    has diverged: it is stopped *before* the next step, so no step overflows."""
    return 1e3 * max(1.0, float(np.max(np.abs(np.r_[space.low, space.high]))))


def diverging(space, X: np.ndarray) -> np.ndarray:
    """(m,) rows of X that are non-finite, beyond :func:`divergence_limit`, or (robots) within
    0.1 rad of pitch = +-pi/2 where the ZYX Euler rates blow up (not for a so3 robot)."""
    X = np.atleast_2d(X)
    bad = ~(np.abs(X).max(axis=1) <= divergence_limit(space))    # NaN-safe
    if space.attitude_indices.size == 3 and space.attitude_form == "euler":   # so3: no singularity
        bad |= ~(np.abs(X[:, space.attitude_indices[1]]) <= 0.5 * np.pi - 0.1)
    return bad


def steer_nonlinear(space, X0, targets, K, S, max_steps: int | None = None) -> SteerBatch:
    """m closed-loop LQR rollouts at once: from X0[i] towards targets[i] under gain K[i] (nu, d),
    reach test with S[i] (d, d). Each stops when it reaches its target (end state := target)."""
    nx, nu = space.nx, space.nu
    X = np.array(X0, float, ndmin=2)
    T = np.asarray(targets, float).reshape(X.shape)
    K = np.asarray(K, float).reshape(X.shape[0], nu, nx)
    S = np.asarray(S, float).reshape(X.shape[0], nx, nx)
    N = space.steer_steps if max_steps is None else int(max_steps)
    m = X.shape[0]
    states = np.empty((m, N + 1, nx))
    controls = np.zeros((m, N, nu))
    states[:, 0] = X
    steps = np.full(m, N)
    cost = np.zeros(m)
    dx = X - T
    v0 = 0.5 * np.einsum("mi,mij,mj->m", dx, S, dx)
    tol = space.reach_tolerance * np.maximum(v0, 1e-12)
    reached = v0 <= tol
    steps[reached] = 0
    active = ~reached
    _roll(space, X, T, K, S, N, states, controls, steps, cost, reached, active, tol)
    return SteerBatch(states, controls, steps, cost, reached)


def _roll(space, X, T, K, S, N, states, controls, steps, cost, reached, active, tol) -> None:
    for k in range(N):
        if not active.any():
            states[:, k + 1:] = states[:, k:k + 1]
            break
        dx = X - T
        U = np.clip(np.einsum("mij,mj->mi", K, dx), space.u_low, space.u_high)
        U[~active] = 0.0
        stage = 0.5 * (np.einsum("mi,ij,mj->m", dx, space.Q, dx) + np.einsum("mi,ij,mj->m", U, space.R, U))
        diverged = active & diverging(space, X)
        if diverged.any():  # the closed loop is blowing up (e.g. near the Euler singularity): stop there
            steps[diverged] = k
            active &= ~diverged
            U[diverged] = 0.0
        cost += np.where(active, stage, 0.0)
        # only live rows are stepped (stopped ones from their target, a harmless point)
        X_next = rk4(space, np.where(active[:, None], X, T), U)
        X = np.where(active[:, None], X_next, X)
        controls[:, k] = U
        dx = X - T
        v = 0.5 * np.einsum("mi,mij,mj->m", dx, S, dx)
        now = active & (v <= tol)
        if now.any():
            X[now] = T[now]
            steps[now] = k + 1
            reached |= now
            active &= ~now
        states[:, k + 1] = X


# ---------------------------------------------------------------------------- the linear closed loop
def steer_linear(space, X0, targets, entries, max_steps: int | None = None):
    """m steers on the LINEAR closed loop about each target: with dx = x - target, u = K dx and the
    model linearised at the operating point x_op (at rest), dx_{k+1} = A_cl dx_k + g,
    g = (A - I)(target - x_op) (nonzero when the target moves), so dx_k = A_cl^k dx_0 + G_k g.
    entries[i] is the :class:`~.local_lqr.LinearEntry` id of target i (one id for all). A steer
    reaches its target at the first k with V_k <= reach_tolerance V_0 (end state := target; only
    rest targets can be reached); cost = the stage-cost sum over the taken steps (= V_0 - V_k for
    a rest target); ``within_limits``: every input inside limits. Evaluated from precomputed
    quadratic forms, states materialised only when asked (:mod:`.linear_steer`)."""
    return linear_steer.steer_linear(space, X0, targets, entries, max_steps)


# ---------------------------------------------------------------------------- dispatch and flights
def steer_many(space, X0, targets, locals_, max_steps: int | None = None, about=None) -> SteerBatch:
    """Steer X0[i] -> targets[i] with the LQR ``locals_[i]`` (a LocalLQR or a list of them) on
    the model ``steer_model`` says (linear closed loop, clipped nonlinear RK4 rollout, or the
    fixed-final-state steer at its best horizon, its cost about ``about``: None = the target)."""
    X = np.array(X0, float, ndmin=2)
    if isinstance(locals_, LocalLQR) and space.steer_model != "nonlinear":   # one LQR: its entry for all rows
        return steer_entries(space, X, targets, locals_.entry, max_steps, about)
    locs = [locals_] * X.shape[0] if isinstance(locals_, LocalLQR) else list(locals_)
    if space.steer_model == "nonlinear":
        return steer_nonlinear(space, X, targets, np.array([l.K for l in locs]), np.array([l.S for l in locs]),
                               max_steps)
    return steer_entries(space, X, targets, np.array([l.entry for l in locs]), max_steps, about)


def steer_entries(space, X0, targets, entries, max_steps: int | None = None, about=None):
    """The linear-model steers (``linear`` or ``fixed_time``) with target i's cached entry
    ``entries[i]``; ``about``: the fixed-time cost's reference (ignored by the closed loop)."""
    if space.steer_model == "fixed_time":
        return fixed_time_steer.steer_fixed(space, X0, targets, entries, max_steps, about)
    return steer_linear(space, X0, targets, entries, max_steps)


def extension(space, x0, target, local, max_steps: int | None = None, about=None):
    """(steer, target) of an extension x0 -> target on the linear models, the target pulled
    towards x0 until the steer is feasible (inputs scale with the offset; None when it never is).
    Closed loop: by the factor that brings its inputs inside the limits, rechecked once (the
    pulled-in target may fall in another attitude cell). Fixed time: the best horizon within the
    connection budget, halving the offset twice. Nonlinear rollouts clip their inputs: as steered."""
    if space.steer_model == "nonlinear":
        return steer_many(space, x0[None], target[None], local, max_steps), target
    if space.steer_model == "fixed_time":
        for alpha in (1.0, 0.5, 0.25):
            t = target if alpha == 1.0 else x0 + alpha * (target - x0)
            loc = local if alpha == 1.0 else space.local(t)
            out = fixed_time_steer.steer_fixed(space, x0[None], t[None], loc.entry, space.connect_budget, about)
            if out.reached[0]:
                return out, t
        return None, target
    for _ in range(2):
        out = steer_many(space, x0[None], target[None], local, max_steps)
        if out.within_limits[0]:
            return out, target
        alpha = limit_scale(out.controls[0], space.u_low, space.u_high)
        target = x0 + alpha * (target - x0)
        local = space.local(target)
    out = steer_many(space, x0[None], target[None], local, max_steps)
    return (out, target) if out.within_limits[0] else (None, target)


def steer(space, x_from, x_to, max_steps: int | None = None) -> Steer:
    """The LQR steering from ``x_from`` towards ``x_to``, truncated at ``max_steps`` (default
    ``steer_steps``): (states (n+1, d), controls (n, nu), cost, reached)."""
    x_from = as_array(x_from, "x_from", (space.nx,))
    x_to = as_array(x_to, "x_to", (space.nx,))
    out = steer_many(space, x_from[None], x_to[None], space.local(x_to), max_steps)
    xs, us = out.trajectory(0)
    return Steer(xs.copy(), us.copy(), float(out.cost[0]), bool(out.reached[0]))


def track_nonlinear(space, x0, targets, steps) -> tuple[np.ndarray, np.ndarray]:
    """Fly a chain of edges on the nonlinear RK4 model: edge j runs u = clip(K_j (x - t_j)) for
    steps[j] steps (K_j of target t_j). Returns (states (sum+1, d), controls (sum, nu)); a flight
    that diverges (:func:`diverging`) stops there, so it returns fewer states than sum + 1. One
    state at a time through the dynamics' single-state ``f`` (no per-row batching overhead)."""
    x = np.asarray(x0, float).copy()
    xs, us = [x], []
    f = space.dynamics.f
    for t, n in zip(np.asarray(targets, float), steps):
        K = space.local(t).K
        for _ in range(int(n)):
            if diverging(space, x[None])[0]:
                return np.array(xs), np.array(us).reshape(-1, space.nu)
            u = np.clip(K @ (x - t), space.u_low, space.u_high)
            x = rk4_step(f, x, u, space.dt)
            xs.append(x)
            us.append(u)
    return np.array(xs), np.array(us).reshape(-1, space.nu)


def follow_nonlinear(space, states, controls, gains) -> tuple[np.ndarray, np.ndarray]:
    """Fly a planned trajectory on the nonlinear RK4 model: u_k = clip(controls[k] + gains[k]
    (x_k - states[k])) (gains (N, nu, d), the LQR of each edge's target). Returns (states, controls)
    like :func:`track_nonlinear` (fewer states when the flight diverges)."""
    x = np.asarray(states[0], float).copy()
    xs, us = [x], []
    f = space.dynamics.f
    for k in range(len(controls)):
        if diverging(space, x[None])[0]:
            break
        u = np.clip(controls[k] + gains[k] @ (x - states[k]), space.u_low, space.u_high)
        x = rk4_step(f, x, u, space.dt)
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us).reshape(-1, space.nu)


def edge_cost(space, states, controls, target) -> float:
    """The LQR stage cost of a trajectory measured relative to ``target`` (its end state)."""
    if kernels.ENABLED:
        return float(kernels.edge_cost(np.asarray(states, float), np.asarray(controls, float),
                                       np.asarray(target, float), space.Q, space.R))
    dx = np.asarray(states, float)[:-1] - np.asarray(target, float)
    u = np.asarray(controls, float)
    return float(0.5 * (np.einsum("ni,ij,nj->", dx, space.Q, dx) + np.einsum("ni,ij,nj->", u, space.R, u)))


def limit_scale(controls: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """The largest alpha in (0, 1] with alpha * controls inside [low, high] (linear in the offset)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        over = np.maximum(np.where(controls > 0, controls / high, 0.0), np.where(controls < 0, controls / low, 0.0))
    worst = float(np.nanmax(over)) if over.size else 0.0
    return 1.0 if worst <= 1.0 else 0.999 / worst
