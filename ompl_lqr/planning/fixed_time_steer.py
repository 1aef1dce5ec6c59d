"""Fixed-final-state LQR steering with a free final time (Webb & van den Berg's Kinodynamic RRT*
steer) on the discrete linear model about one operating point: ``steer_model: fixed_time``.

About an equilibrium x_op (y = x - x_op, y_{k+1} = A y_k + B u_k, the entry's series discretisation)
the steer from a state a to a target b in exactly N steps is the LQ problem

    min  sum_{k<N} 1/2 (y_k - w)' Q (y_k - w) + 1/2 u_k' R u_k    s.t.  y_0 = a,  y_N = b,

w the cost's reference (the goal: the tree's cost is then the linear model's version of the flown
cost about the goal, which also charges every second spent away from it; or the target itself).
Its optimum is linear in s = [a; b; w] (3d): u_k = U_N[k] s, y_k = Y_N[k] s, cost 1/2 s' P_N s.
P_N for every N comes from one backward recursion on the augmented state s (b and w constant):
for N = kappa (the controllability index, here 2) a condensed KKT solve, then the Riccati step
P_r = Qs + A_s' P A_s - A_s' P B_s (R + B_s' P B_s)^-1 B_s' P A_s (Qs = E'QE, E = [I, 0, -I]) gives
the gains G_r of "r steps to go", and the maps Y_N, U_N follow forward. Everything is precomputed
per (entry, N) for a ladder of horizons (:func:`ladder`); the free final time is the best N: the
cheapest horizon whose inputs stay inside the actuator limits and whose states stay inside the
planning bounds (velocities and rates included). Targets may move (a sampled velocity): the
target is just a state, reached exactly on the linear model.

:class:`FixedSteer` has the interface of :class:`~.steering.SteerBatch`; :func:`metric_to_all` is the
vectorised min over N of the quadratic forms for all tree nodes (node-side terms cached per entry),
masked to the horizons the velocity bounds allow (N dt v_max >= the configuration change).
tests/test_fixed_time_steer.py checks the forms against a brute-force KKT solve to 1e-9.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OmplLqrError
from .linear_steer import _packed, _packing

SLACK = 1.05          # the horizon mask of the metric: N dt v_max >= |change| / SLACK
BOUND_TOL = 1e-9      # states and inputs may touch their bounds to rounding


def ladder(max_steps: int, ratio: float = 1.2, low: int = 2) -> np.ndarray:
    """The horizons tried (steps): every integer from ``low`` up to 8, then a geometric ladder of
    ``ratio`` up to ``max_steps`` (which is always included)."""
    out, n = [], int(low)
    while n < max_steps:
        out.append(n)
        n = n + 1 if n < 8 else max(n + 1, int(round(n * ratio)))
    out.append(int(max_steps))
    return np.array(sorted(set(out)), dtype=np.int64)


def controllability_index(A: np.ndarray, B: np.ndarray) -> int:
    """The smallest k with rank [B, AB, ..., A^{k-1} B] = d (OmplLqrError when there is none)."""
    d = A.shape[0]
    blocks, M = [], B
    for k in range(1, d + 1):
        blocks.append(M)
        if np.linalg.matrix_rank(np.hstack(blocks)) == d:
            return k
        M = A @ M
    raise OmplLqrError("fixed_time steering: the linear model is not controllable about this operating point")


def condensed(A, B, Q, R, N: int):
    """(Y (N+1, d, 3d), U (N, nu, 3d), P (3d, 3d)) of the N-step problem by one KKT solve with the
    matrix right-hand side of s = [a; b; w] (the recursion's base case; O(N^3 nu^3))."""
    d, nu = B.shape
    Ea, Eb, Ew = (np.eye(d, 3 * d, k) for k in (0, d, 2 * d))
    Phi = [np.linalg.matrix_power(A, k) for k in range(N + 1)]
    C = np.zeros((N + 1, d, N * nu))
    for k in range(1, N + 1):
        for j in range(k):
            C[k, :, j * nu:(j + 1) * nu] = Phi[k - 1 - j] @ B
    H = np.kron(np.eye(N), R) + sum(C[k].T @ Q @ C[k] for k in range(N))
    F = sum(C[k].T @ Q @ (Phi[k] @ Ea - Ew) for k in range(N))
    K = np.block([[H, C[N].T], [C[N], np.zeros((d, d))]])
    L = np.linalg.solve(K, np.vstack([-F, Eb - Phi[N] @ Ea]))[: N * nu]
    U = L.reshape(N, nu, 3 * d)
    Y = np.array([Phi[k] @ Ea + C[k] @ L for k in range(N + 1)])
    P = sum((Y[k] - Ew).T @ Q @ (Y[k] - Ew) + U[k].T @ R @ U[k] for k in range(N))
    return Y, U, 0.5 * (P + P.T)


@dataclass(frozen=True)
class HorizonForms:
    """The fixed-final-state steers of one entry for the horizons ``N`` (ascending): cost forms
    ``P`` (nN, 3d, 3d) and packed ``Pp`` (nN, p) of 1/2 s'P s; the node-side blocks for the metric
    (``Paa`` packed (nN, p_d), ``Plin`` (nN, d, 2d) = [P_ab, P_aw], ``Pbw`` packed (nN, p_2d));
    the maps ``Y`` (sum(N+1), d, 3d) and ``U`` (sum N, nu, 3d) of all horizons concatenated
    (horizon h: rows ``ys[h]:ys[h+1]``, ``us[h]:us[h+1]``); ``x_op``."""

    N: np.ndarray
    P: np.ndarray
    Pp: np.ndarray
    Paa: np.ndarray
    Plin: np.ndarray
    Pbw: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    ys: np.ndarray
    us: np.ndarray
    x_op: np.ndarray

    @classmethod
    def build(cls, A, B, Q, R, x_op, horizons) -> "HorizonForms":
        d, nu = B.shape
        kappa = controllability_index(A, B)
        N = np.asarray([n for n in horizons if n >= kappa], dtype=np.int64)
        Yc, Uc, P = condensed(A, B, Q, R, kappa)
        As = np.eye(3 * d)
        As[:d, :d] = A
        E = np.eye(d, 3 * d) - np.eye(d, 3 * d, 2 * d)
        Qs = E.T @ Q @ E
        gains, forms = {}, {kappa: P}
        for r in range(kappa + 1, int(N.max()) + 1):      # r steps to go: the Riccati step of s
            BP = B.T @ P[:d]                               # B_s' P (nu, 3d)
            X = BP @ As                                    # B_s' P A_s
            G = -np.linalg.solve(R + BP[:, :d] @ B, X)
            P = Qs + As.T @ P @ As + X.T @ G
            P = 0.5 * (P + P.T)
            gains[r], forms[r] = G, P
        rest = np.vstack([np.eye(d, 3 * d, d), np.eye(d, 3 * d, 2 * d)])    # the b and w rows of s
        Yp, Up = cls._forward(A, B, N, kappa, gains, rest)
        tails = np.concatenate([Yp[np.arange(len(N)), N - kappa], np.broadcast_to(rest, (len(N),) + rest.shape)], axis=1)
        Ys, Us = [], []
        for i, n in enumerate(N):       # the last kappa steps of each horizon: the condensed solution
            Up[i, n - kappa:n] = Uc @ tails[i]
            Yp[i, n - kappa:n + 1] = Yc @ tails[i]
            Ys.append(Yp[i, : n + 1])
            Us.append(Up[i, :n])
        Pn = np.array([forms[int(n)] for n in N])
        ys = np.r_[0, np.cumsum(N + 1)]
        us = np.r_[0, np.cumsum(N)]
        return cls(N, Pn, _packed(Pn), _packed(Pn[:, :d, :d]), np.ascontiguousarray(Pn[:, :d, d:]),
                   _packed(Pn[:, d:, d:]), np.concatenate(Ys), np.concatenate(Us), ys, us, np.asarray(x_op, float).copy())

    @staticmethod
    def _forward(A, B, N, kappa, gains, rest):
        """The maps Y (nN, max N + 1, d, 3d), U (nN, max N, nu, 3d) of every horizon up to its last
        kappa steps, stepped together: at step k horizon n uses the gain of n - k steps to go."""
        d, nu = B.shape
        Yp = np.zeros((len(N), int(N.max()) + 1, d, 3 * d))
        Up = np.zeros((len(N), int(N.max()), nu, 3 * d))
        Yp[:, 0] = np.eye(d, 3 * d)
        G = np.zeros((int(N.max()) + 1, nu, 3 * d))
        for r, g in gains.items():
            G[r] = g
        R = np.broadcast_to(rest, (len(N),) + rest.shape)
        for k in range(int(N.max()) - kappa):
            act = np.flatnonzero(N - k > kappa)
            sk = np.concatenate([Yp[act, k], R[: act.size]], axis=1)          # (a, 3d, 3d): s_k from s_0
            Up[act, k] = G[N[act] - k] @ sk
            Yp[act, k + 1] = A @ Yp[act, k] + B @ Up[act, k]
        return Yp, Up

    def count(self, max_steps: int) -> int:
        """How many horizons are <= ``max_steps`` (a prefix of the ladder)."""
        return int(np.searchsorted(self.N, int(max_steps), side="right"))

    def path(self, h: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states (N+1, d), controls (N, nu)) of horizon index ``h`` for one s (3d,)."""
        Y = self.Y[self.ys[h]:self.ys[h + 1]] @ s + self.x_op
        return Y, self.U[self.us[h]:self.us[h + 1]] @ s


class Limits:
    """The input limits and the state bounds a fixed-time steer must respect, per horizon: the
    inputs inside the actuator limits, the rates (the second half of an even-sized state:
    velocities and attitude rates) inside the planning bounds (odd-sized states: every coordinate;
    positions are the collision checker's workspace test)."""

    def __init__(self, space, forms: HorizonForms):
        d = space.nx
        self.dims = np.arange(d // 2, d) if d % 2 == 0 else np.arange(d)
        span = (space.high - space.low)[self.dims]
        self.u_low, self.u_high = space.u_low - BOUND_TOL, space.u_high + BOUND_TOL
        self.x_low = space.low[self.dims] - forms.x_op[self.dims] - BOUND_TOL * span
        self.x_high = space.high[self.dims] - forms.x_op[self.dims] + BOUND_TOL * span
        self.Yr = np.ascontiguousarray(forms.Y[:, self.dims, :])     # the checked rows of the state maps

    def feasible(self, forms: HorizonForms, S: np.ndarray, h: int) -> np.ndarray:
        """(m,) horizon index ``h`` keeps the inputs and the checked states of the rows ``S``
        (m, 3d) inside their limits."""
        U = forms.U[forms.us[h]:forms.us[h + 1]] @ S.T                    # (N, nu, m)
        ok = ((U >= self.u_low[:, None]) & (U <= self.u_high[:, None])).all(axis=(0, 1))
        if ok.any():
            Y = self.Yr[forms.ys[h]:forms.ys[h + 1]] @ S[ok].T            # (N+1, r, m_ok)
            ok[ok] = ((Y >= self.x_low[:, None]) & (Y <= self.x_high[:, None])).all(axis=(0, 1))
        return ok


def _forms(space, e: int) -> tuple[HorizonForms, Limits]:
    ent = space.entry(int(e))
    if ent.fixed is None:
        raise OmplLqrError("fixed_time steering needs a space with steer_model 'fixed_time'")
    return ent.fixed, ent.fixed_limits


def augmented(forms: HorizonForms, X0, T, about) -> np.ndarray:
    """(m, 3d) s = [x0 - x_op; target - x_op; w - x_op] (w = ``about``, or the target when None)."""
    X0, T = np.atleast_2d(X0), np.atleast_2d(T)
    out = np.empty((len(T), 3 * T.shape[1]))
    d = T.shape[1]
    out[:, :d], out[:, d:2 * d] = X0 - forms.x_op, T - forms.x_op
    out[:, 2 * d:] = out[:, d:2 * d] if about is None else np.asarray(about, float) - forms.x_op
    return out


def costs(forms: HorizonForms, S: np.ndarray, count: int | None = None) -> np.ndarray:
    """(m, count) 1/2 s'P_N s for every horizon (packed forms: one matrix product)."""
    i, j, _ = _packing(S.shape[1])
    count = len(forms.N) if count is None else count
    return 0.5 * ((S[:, i] * S[:, j]) @ forms.Pp[:count].T)


def horizon_mask(space, forms: HorizonForms, X0, T, count: int | None = None) -> np.ndarray:
    """(m, count) horizons long enough for the velocity bounds to cover the configuration change
    (first half of the state: configuration, second half: its rates; all True otherwise)."""
    X0, T = np.atleast_2d(X0), np.atleast_2d(T)
    count = len(forms.N) if count is None else count
    d = space.nx
    if d % 2:
        return np.ones((len(X0), count), bool)
    nc = d // 2
    vmax = np.maximum(np.abs(space.low[nc:]), np.abs(space.high[nc:])) * space.dt
    need = np.max(np.abs(T[:, :nc] - X0[:, :nc]) / vmax, axis=1) / SLACK
    return forms.N[None, :count] >= need[:, None]


def masked_min(J: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(m,) min over the allowed horizons (rows with none allowed: the longest horizon's cost)."""
    V = np.where(mask, J, np.inf).min(axis=1)
    return np.where(np.isfinite(V), V, J[:, -1])


def min_cost(space, X0, T, entries, about=None) -> np.ndarray:
    """(m,) the metric: min over the allowed horizons of the optimal cost X0[i] -> T[i] (no limits
    tested), target i's entry ``entries[i]`` (one id for all, or (m,))."""
    X0, T = np.broadcast_arrays(np.atleast_2d(np.asarray(X0, float)), np.atleast_2d(np.asarray(T, float)))
    ids = np.broadcast_to(np.asarray(entries, np.int64), (len(X0),))
    out = np.empty(len(X0))
    for e in np.unique(ids):
        rows = np.flatnonzero(ids == e)
        forms, _ = _forms(space, e)
        S = augmented(forms, X0[rows], T[rows], about)
        out[rows] = masked_min(costs(forms, S), horizon_mask(space, forms, X0[rows], T[rows]))
    return out


def metric_to_all(tree, x, local, space, about=None) -> np.ndarray:
    """(n,) :func:`min_cost` from every tree node to ``x`` (``local``: x's LQR, its entry): the
    node-side term 1/2 a'P_aa a is kept per entry and extended by the nodes added since, the
    rest is one (n, d) x (d, nN) product."""
    n, e = tree.n, int(local.entry)
    forms, _ = _forms(space, e)
    nN = len(forms.N)
    key = ("fixed", e)
    q, done = tree._metric_rows.get(key, (None, 0))
    if q is None or q.shape[0] < n:
        q2 = np.empty((tree.capacity, nN))
        if q is not None:
            q2[:done] = q[:done]
        q = q2
    if done < n:
        A = tree.X[done:n] - forms.x_op
        i, j, _ = _packing(A.shape[1])
        q[done:n] = 0.5 * ((A[:, i] * A[:, j]) @ forms.Paa.T)
    tree._metric_rows[key] = (q, n)
    x = np.asarray(x, float)
    b = x - forms.x_op
    w = b if about is None else np.asarray(about, float) - forms.x_op
    bw = np.concatenate([b, w])
    lin = forms.Plin @ bw                                              # (nN, d)
    i, j, _ = _packing(bw.size)
    const = 0.5 * (forms.Pbw @ (bw[i] * bw[j]))
    J = q[:n] + (tree.X[:n] - forms.x_op) @ lin.T + const
    return masked_min(J, horizon_mask(space, forms, tree.X[:n], x[None]))


class FixedSteer:
    """m fixed-final-state steers, each at its best feasible horizon (the interface of
    :class:`~.steering.SteerBatch`): ``steps`` (the horizon, or the cheapest unconstrained one when
    none is feasible), ``cost`` (1/2 s'P_N s about the reference), ``reached`` (a feasible horizon
    exists: inputs inside the limits, states inside the bounds; the target is then reached exactly
    on the linear model), ``within_limits`` (the same); states materialised on request."""

    def __init__(self, space, X0, T, ids, S, h):
        self._space, self._X0, self._T, self._ids, self._S, self._h = space, X0, T, ids, S, h
        m = len(X0)
        self.steps = np.zeros(m, dtype=np.int64)
        self.cost = np.full(m, np.inf)
        self.reached = np.zeros(m, bool)

    @property
    def within_limits(self) -> np.ndarray:
        return self.reached

    def feasible(self) -> np.ndarray:
        return self.reached

    def _path(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        forms, _ = _forms(self._space, self._ids[i])
        X, U = forms.path(int(self._h[i]), self._S[i])
        if self.reached[i]:
            X[-1] = self._T[i]      # exact on the linear model: no rounding drift into the tree
        return X, U

    def trajectory(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        return self._path(int(i))

    def trajectories(self, rows) -> np.ndarray:
        """(r, max N + 1, d) the rows' states, each padded with its end state."""
        rows = np.asarray(rows, dtype=np.int64)
        L = int(self.steps[rows].max()) + 1 if rows.size else 1
        out = np.empty((rows.size, L, self._space.nx))
        for r, i in enumerate(rows):
            X, _ = self._path(int(i))
            out[r, : len(X)] = X
            out[r, len(X):] = X[-1]
        return out


def steer_fixed(space, X0, targets, entries, max_steps: int | None = None, about=None) -> FixedSteer:
    """m fixed-final-state steers X0[i] -> targets[i] (entry ``entries[i]``, one id for all or (m,)),
    each at the cheapest horizon <= ``max_steps`` (default: the ladder's longest) that keeps the
    inputs inside the limits and the rates inside the bounds; cost about ``about`` (None: the
    target). Horizons are tried cheapest first, skipping those :func:`horizon_mask` rules out (a
    necessary condition for the chains of integrators planned here: per step a coordinate moves by
    dt times the mean of two rates inside their bounds)."""
    X0 = np.array(X0, float, ndmin=2)
    T = np.asarray(targets, float).reshape(X0.shape)
    m = len(X0)
    ids = np.asarray(entries, np.int64)
    ids = np.full(m, int(ids)) if ids.ndim == 0 else ids.copy()
    S = np.zeros((m, 3 * space.nx))
    h = np.zeros(m, dtype=np.int64)
    out = FixedSteer(space, X0, T, ids, S, h)
    for e in (ids[:1] if m == 1 or (ids == ids[0]).all() else np.unique(ids)):
        rows = np.arange(m) if m == 1 or (ids == e).all() else np.flatnonzero(ids == e)
        forms, limits = _forms(space, e)
        count = forms.count(space.connect_budget if max_steps is None else max_steps)
        if count == 0:
            continue
        S[rows] = Sr = augmented(forms, X0[rows], T[rows], about)
        J = costs(forms, Sr, count)
        J = np.where(horizon_mask(space, forms, X0[rows], T[rows], count), J, np.inf)
        best = _first_feasible(forms, limits, Sr, J)
        found = best >= 0
        best = np.where(found, best, J.argmin(axis=1))
        h[rows] = best
        out.steps[rows] = forms.N[best]
        out.reached[rows] = found
        out.cost[rows] = np.where(found, J[np.arange(len(rows)), best], np.inf)
    return out


def _first_feasible(forms: HorizonForms, limits: Limits, S: np.ndarray, J: np.ndarray) -> np.ndarray:
    """(m,) per row the cheapest finite-cost horizon index that is feasible, or -1."""
    order = np.argsort(J, axis=1)
    best = np.full(len(S), -1)
    if len(S) == 1:
        for hh in order[0]:
            if not np.isfinite(J[0, hh]):
                break
            if limits.feasible(forms, S, int(hh))[0]:
                best[0] = hh
                break
        return best
    for t in range(J.shape[1]):          # horizons cheapest first: the first feasible one is the best
        open_ = np.flatnonzero(best < 0)
        open_ = open_[np.isfinite(J[open_, order[open_, t]])]
        if open_.size == 0:
            break
        for hh in np.unique(order[open_, t]):
            r = open_[order[open_, t] == hh]
            best[r[limits.feasible(forms, S[r], int(hh))]] = hh
    return best
