"""The linear closed-loop LQR steer from precomputed quadratic forms: LQR-RRT*'s hot path.

About one operating point (a :class:`~.local_lqr.LinearEntry`) the closed loop towards a target is
dx_k = Phi_k dx_0 + G_k g (dx = x - target, g = (A - I)(target - x_op), zero for a target at rest),
i.e. dx_k = Z_k z with z = [dx_0; g] and Z_k = [Phi_k, G_k]. What a planner decides from a steer
is a quadratic or linear form in z, precomputed once per entry (:class:`SteerForms`):

* V_k = 1/2 z' (Z_k' S Z_k) z: the reach test (the first k with V_k <= reach_tolerance V_0);
* the stage-cost sum up to step k, 1/2 z' W_k z with W_k = sum_{j<k} Z_j' (Q + K'RK) Z_j: the cost;
* the inputs u_k = (K Z_k) z: the input-limit test, evaluated only when asked (it matters only for
  the steers that reach, and for the extension).

The symmetric forms are stored packed (the upper triangle, off-diagonal terms doubled), so V for all
k and all rows is one matrix product with the rows' z_i z_j products; a target at rest (g = 0) uses
the d x d blocks. States and controls are materialised by the plain formula Phi_k dx_0 + G_k g only
for the rows a caller takes (:meth:`LinearSteer.trajectory`: the extension, the few candidates that
are collision-checked). The results equal the materialised computation of every rollout to
rounding (tests/test_linear_steer.py checks them against it).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from . import kernels


@lru_cache(maxsize=None)
def _packing(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, weights) of the upper triangle of an n x n symmetric form: z'Mz =
    sum_p weights_p M[rows_p, cols_p] z[rows_p] z[cols_p]."""
    i, j = np.triu_indices(n)
    return i, j, np.where(i == j, 1.0, 2.0)


def _packed(forms: np.ndarray) -> np.ndarray:
    """(..., n, n) symmetric forms -> (..., n(n+1)/2) with the off-diagonal terms doubled."""
    i, j, w = _packing(forms.shape[-1])
    return np.ascontiguousarray(forms[..., i, j] * w)


@dataclass(frozen=True)
class SteerForms:
    """The forms of one entry for horizons up to N (k = 0..N), on z = [dx0; g] (2d wide) and on
    dx0 alone (``*0``: a target at rest): ``V`` (N+1, p) packed Z_k'SZ_k, ``W`` (N+1, p) packed
    cumulative stage-cost forms (W_0 = 0), ``U`` (N, nu, 2d) = K Z_k; ``drift`` = (A - I)' and
    ``x_op`` give g = (target - x_op) @ drift."""

    V: np.ndarray
    W: np.ndarray
    U: np.ndarray
    V0: np.ndarray
    W0: np.ndarray
    U0: np.ndarray
    drift: np.ndarray
    x_op: np.ndarray

    @classmethod
    def build(cls, Phi, G, K, S, Q, R, A, x_op) -> "SteerForms":
        d = Phi.shape[1]
        Z = np.concatenate([Phi, G], axis=2)                     # (N+1, d, 2d)
        V = np.einsum("kji,jl,klm->kim", Z, S, Z)
        stage = np.einsum("kji,jl,klm->kim", Z[:-1], Q + K.T @ R @ K, Z[:-1])
        W = np.concatenate([np.zeros((1, 2 * d, 2 * d)), np.cumsum(stage, axis=0)])
        U = np.einsum("ij,kjl->kil", K, Z[:-1])
        return cls(_packed(V), _packed(W), U, _packed(V[:, :d, :d]), _packed(W[:, :d, :d]),
                   np.ascontiguousarray(U[:, :, :d]), np.ascontiguousarray((A - np.eye(d)).T), x_op.copy())


class LinearSteer:
    """m linear closed-loop steers: ``steps``, ``cost``, ``reached`` (m,) from the forms,
    ``within_limits`` (m,) on first use, :meth:`feasible` testing the limits of the reached rows
    only; states and controls materialised on request (:meth:`trajectory`, :meth:`trajectories`,
    :attr:`states`). Same interface as :class:`~.steering.SteerBatch` (rows of ``states`` past
    ``steps[i]`` repeat the end state, ``controls`` are zero there)."""

    def __init__(self, space, T, dx0, ids, N):
        self._space, self._T, self._dx0, self._ids, self._N = space, T, dx0, ids, N
        m = T.shape[0]
        self.steps = np.empty(m, dtype=np.int64)
        self.cost = np.empty(m)
        self.reached = np.empty(m, bool)
        self._g = np.zeros(dx0.shape)
        self._within = None
        self._states = self._controls = None

    # ------------------------------------------------------------------ input limits
    @property
    def within_limits(self) -> np.ndarray:
        """(m,) every input of the steps taken inside the space's limits."""
        if self._within is None:
            self._within = self._limits(np.arange(self._T.shape[0]))
        return self._within

    def feasible(self) -> np.ndarray:
        """(m,) reached and inside the input limits (the limits are evaluated for reached rows only)."""
        if self._within is not None:
            return self.reached & self._within
        ok = self.reached.copy()
        rows = np.flatnonzero(ok)
        if rows.size:
            ok[rows] = self._limits(rows)
        return ok

    def _limits(self, rows: np.ndarray) -> np.ndarray:
        sp, N = self._space, self._N
        if rows.size == 1:   # one steer (the extension, a goal connection)
            r = int(rows[0])
            forms = sp.entry(int(self._ids[r])).forms
            g = self._g[r]
            U = forms.U[:N] @ np.concatenate((self._dx0[r], g)) if g.any() else forms.U0[:N] @ self._dx0[r]
            n = int(self.steps[r])
            return np.array([bool(((U[:n] <= sp.u_high) & (U[:n] >= sp.u_low)).all())])
        out = np.empty(rows.size, bool)
        for e in np.unique(self._ids[rows]):
            sel = np.flatnonzero(self._ids[rows] == e)
            r = rows[sel]
            forms = sp.entry(int(e)).forms
            g = self._g[r]
            if g.any():
                U = forms.U[:N] @ np.concatenate([self._dx0[r], g], axis=1).T       # (N, nu, r)
            else:
                U = forms.U0[:N] @ self._dx0[r].T
            bad = ~((U <= sp.u_high[:, None]) & (U >= sp.u_low[:, None])).all(axis=1)  # (N, r); NaN is bad
            out[sel] = np.where(bad.any(axis=0), bad.argmax(axis=0), N) >= self.steps[r]
        return out

    # ------------------------------------------------------------------ states and controls
    def _rollout(self, rows) -> tuple[np.ndarray, np.ndarray]:
        """(states (r, N+1, d), controls (r, N, nu)) of ``rows``, by the plain closed-loop formula."""
        sp, N = self._space, self._N
        rows = np.asarray(rows, dtype=np.int64)
        X = np.empty((rows.size, N + 1, sp.nx))
        Uc = np.empty((rows.size, N, sp.nu))
        for r, i in enumerate(rows):
            ent = sp.entry(int(self._ids[i]))
            g = self._g[i]
            if kernels.ENABLED:
                kernels.rollout_row(ent.Phi, ent.G, ent.K, self._dx0[i], g, self._T[i], int(self.steps[i]),
                                    bool(self.reached[i]), X[r], Uc[r])
                continue
            dX = ent.Phi[: N + 1] @ self._dx0[i]
            if g.any():
                dX += ent.G[: N + 1] @ g
            Uc[r] = dX[:N] @ ent.K.T
            n = int(self.steps[i])
            dX[n:] = 0.0 if self.reached[i] else dX[n]
            Uc[r, n:] = 0.0
            X[r] = self._T[i] + dX
        return X, Uc

    def trajectory(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(states (n+1, d), controls (n, nu)) of rollout ``i`` (n = steps[i])."""
        n = int(self.steps[i])
        if self._states is not None:
            return self._states[i, : n + 1], self._controls[i, :n]
        X, U = self._rollout([i])
        return X[0, : n + 1], U[0, :n]

    def trajectories(self, rows) -> np.ndarray:
        """(r, N+1, d) the full state rows of ``rows`` (for one batched collision check)."""
        return self._rollout(rows)[0]

    @property
    def states(self) -> np.ndarray:
        self._materialise()
        return self._states

    @property
    def controls(self) -> np.ndarray:
        self._materialise()
        return self._controls

    def _materialise(self) -> None:
        if self._states is None:
            self._states, self._controls = self._rollout(np.arange(self._T.shape[0]))


def steer_linear(space, X0, targets, entries, max_steps: int | None = None) -> LinearSteer:
    """m steers on the linear closed loop about each target's entry (``entries``: one id or (m,)),
    budget ``max_steps`` (default ``steer_steps``): reached at the first k with V_k <=
    reach_tolerance V_0 (end state := target), cost = the stage-cost sum over the steps taken,
    within_limits = every input of those steps inside the space's limits."""
    X = np.array(X0, float, ndmin=2)
    T = np.asarray(targets, float).reshape(X.shape)
    m = X.shape[0]
    N = space.steer_steps if max_steps is None else int(max_steps)
    ids = np.ascontiguousarray(np.broadcast_to(np.asarray(entries, np.int64), (m,)))   # (a copy when broadcast)
    horizon = space.entry(int(ids[0])).Phi.shape[0]      # one horizon for all entries of a cache
    if horizon <= N:
        raise InputError("max_steps", N, f"exceeds the precomputed horizon {horizon - 1}")
    out = LinearSteer(space, T, X - T, ids, N)
    if kernels.ENABLED:
        _evaluate_compiled(space, out)
        return out
    first = int(ids[0])
    if m > 1 and np.all(ids == first):
        _evaluate(space, out, slice(None), first)
    else:   # one steer (extension, goal), or the rewire's rows with each near node's own LQR
        for r in range(m):
            _evaluate_row(space, out, r, int(ids[r]))
    return out


def _evaluate_row(space, out: LinearSteer, r: int, e: int) -> None:
    """:func:`_evaluate` for one row: the same arithmetic without the batch bookkeeping."""
    ent = space.entry(e)
    N = out._N
    forms = ent.forms
    g = (out._T[r] - forms.x_op) @ forms.drift
    if g.any():
        out._g[r] = g
        z, Vp, Wp = np.concatenate((out._dx0[r], g)), forms.V, forms.W
    else:
        z, Vp, Wp = out._dx0[r], forms.V0, forms.W0
    i, j, _ = _packing(z.shape[0])
    zz = z[i] * z[j]
    V2 = Vp[: N + 1] @ zz
    hit = V2 <= space.reach_tolerance * max(V2[0], 2e-12)
    k = int(hit.argmax())
    steps = k if hit[k] else N
    out.steps[r], out.reached[r] = steps, bool(hit[k])
    out.cost[r] = 0.5 * float(Wp[steps] @ zz)


def _evaluate(space, out: LinearSteer, rows, e: int) -> None:
    """steps, reached, cost of ``rows`` (a slice or indices, all steered with entry ``e``).
    V is evaluated doubled (the test V_k <= tol V_0 is scale-free)."""
    ent = space.entry(e)
    N = out._N
    forms = ent.forms
    dx0 = out._dx0[rows]
    g = (out._T[rows] - forms.x_op) @ forms.drift     # (A - I)(target - x_op): a target that moves drifts
    if g.any():
        out._g[rows] = g
        z, Vp, Wp = np.concatenate([dx0, g], axis=1), forms.V, forms.W
    else:
        z, Vp, Wp = dx0, forms.V0, forms.W0
    i, j, _ = _packing(z.shape[1])
    zz = z[:, i] * z[:, j]                                        # (r, p)
    V2 = Vp[: N + 1] @ zz.T                                       # 2 V_k, (N+1, r)
    hit = V2 <= space.reach_tolerance * np.maximum(V2[0], 2e-12)
    reached = hit.any(axis=0)
    steps = np.where(reached, hit.argmax(axis=0), N)
    out.steps[rows], out.reached[rows] = steps, reached
    out.cost[rows] = 0.5 * np.einsum("rp,rp->r", Wp[steps], zz)


def _evaluate_compiled(space, out: LinearSteer) -> None:
    """steps, reached, cost and within_limits of every row in one :func:`.kernels.steer_batch`
    call, each row on its entry's closed loop (:class:`~.local_lqr.ClosedLoops`)."""
    N = out._N
    out._within = np.empty(out._ids.shape[0], bool)
    kernels.steer_batch(*space.lqr_cache.closed_loops.arrays(), out._ids, out._dx0, out._T, space.reach_tolerance,
                        N, space.u_low, space.u_high, out.steps, out.reached, out.cost, out._g, out._within)
