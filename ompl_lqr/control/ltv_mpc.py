"""Linear time-varying MPC: one sparse OSQP QP per step, linearised along the reference.

Variables (not condensed): z = [dx_0 .. dx_N, du_0 .. du_{N-1}], deviations from the reference
sampled every dt (x_ref,k, u_ref,k). With (A_k, B_k, g_k) the model linearised along the reference
(computed once in :meth:`LTVMPC.reset`):

    min  1/2 sum_k (dx_k'Q dx_k + du_k'R du_k) + 1/2 dx_N'Q_N dx_N      (Q_N: DARE about the end)
    s.t. dx_0 = x - x_ref,0
         dx_{k+1} = A_k dx_k + B_k du_k + g_k                        k = 0..N-1
         lower - u_ref,k <= du_k <= upper - u_ref,k                  (robot.limits)
         h_m(q_mk) + G_m(q_mk)'(p_ref,k + dp_k - q_mk) + s_mk >= margin  k = 1..N, every keep-out m
         0 <= s_mk <= slack_max                          (cost + slack_penalty * s + small s^2)

The keep-out row is the first-order Taylor expansion of h(p) = (p-c)'P(p-c) - 1 about q_mk: the
predicted position pbar_k (the previous solution, shifted; the reference on the first step), moved
radially onto the level set h = margin when it lies inside
(:meth:`EllipsoidConstraints.supporting_halfspaces`: the tangent at an interior point cuts deep
into the free set and made the QP infeasible). h is
convex, so the half-space lies inside the free set. The slack s (exact L1 penalty: zero whenever
the hard QP is feasible with multipliers below the penalty, checked in the tests) keeps the QP
feasible when the linearised model cannot leave the half-spaces in time; ``slack_max`` caps it.
Before this, bench-mpc had 15 steps where OSQP hit max_iter or reported primal infeasibility
(t = 14-15.5 s, between two keep-outs) and 3 flown states inside a keep-out; now none.

The QP has a fixed sparsity pattern (dense A_k, B_k blocks, 3 entries per keep-out row), so OSQP
is set up once per controller and every step only calls ``update(Ax=..., l=..., u=...)`` and a
shifted ``warm_start``. P changes only when a new reference changes Q_N (``update(Px=...)``).
When OSQP fails (infeasible, iteration or time limit) the step falls back to the rest of the
previous plan (status "fallback"), or to the terminal LQR gain if there is none.
"""
from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from ..validation import as_array
from ..errors import InputError
from .base import Controller, StepInfo, register_controller, tracking_problem
from .reference import sample_on_grid

INF = 1e30   # OSQP's infinity
# Soft keep-outs: the linearised row is G dp + s >= margin - h with a slack 0 <= s <= slack_max paid
# for with slack_penalty * s (exact L1 penalty: s = 0 whenever the hard QP is feasible and its
# multiplier is below the penalty) plus a small quadratic SLACK_WEIGHT * penalty * s^2 / 2 that keeps
# OSQP well conditioned.
SLACK_PENALTY = 1e3
SLACK_MAX = 0.5
SLACK_WEIGHT = 1e-2
DEFAULT_OSQP = {"eps_abs": 1e-3, "eps_rel": 1e-3, "max_iter": 4000, "polishing": False, "verbose": False,
                "warm_starting": True, "adaptive_rho": True, "check_termination": 10}


class SparseQPLayout:
    """Index bookkeeping of the QP: where each block sits in z, in the rows and in A's CSC data."""

    def __init__(self, nx: int, nu: int, N: int, n_keepouts: int, position: slice):
        self.nx, self.nu, self.N, self.M = nx, nu, N, n_keepouts
        self.pos = np.arange(nx)[position]
        self.u0 = (N + 1) * nx                       # first input variable
        self.s0 = self.u0 + N * nu                   # first keep-out slack (N blocks of M)
        self.n_var = self.s0 + N * n_keepouts
        self.rows_init = 0
        self.rows_dyn = nx                           # N blocks of nx rows
        self.rows_inp = nx + N * nx                  # N blocks of nu rows
        self.rows_keep = self.rows_inp + N * nu      # N blocks of M rows (stages 1..N)
        self.rows_slack = self.rows_keep + N * n_keepouts   # N blocks of M rows: 0 <= s <= cap
        self.n_con = self.rows_slack + N * n_keepouts
        rows, cols = [], []

        def block(r0, c0, nr, nc):
            r, c = np.meshgrid(np.arange(nr), np.arange(nc), indexing="ij")
            rows.append((r0 + r).ravel())
            cols.append((c0 + c).ravel())

        # Order of the value vector (see values()): I_0, A_k, B_k, -I, I_u, G_k, I_s (keep-out
        # rows), I_s (slack bound rows).
        rows.append(np.arange(nx))
        cols.append(np.arange(nx))
        for k in range(N):
            block(nx + k * nx, k * nx, nx, nx)
        for k in range(N):
            block(nx + k * nx, self.u0 + k * nu, nx, nu)
        rows.append(nx + np.arange(N * nx))
        cols.append(nx + np.arange(N * nx))
        rows.append(self.rows_inp + np.arange(N * nu))
        cols.append(self.u0 + np.arange(N * nu))
        for k in range(N):
            for m in range(n_keepouts):
                rows.append(np.full(self.pos.size, self.rows_keep + k * n_keepouts + m))
                cols.append((k + 1) * nx + self.pos)
        n_s = N * n_keepouts
        rows.append(self.rows_keep + np.arange(n_s))
        cols.append(self.s0 + np.arange(n_s))
        rows.append(self.rows_slack + np.arange(n_s))
        cols.append(self.s0 + np.arange(n_s))
        r, c = np.concatenate(rows), np.concatenate(cols)
        ids = sp.coo_matrix((np.arange(1, r.size + 1, dtype=float), (r, c)), shape=(self.n_con, self.n_var)).tocsc()
        ids.sort_indices()
        self.perm = ids.data.astype(int) - 1        # CSC slot -> position in the value vector
        self.A_indices, self.A_indptr = ids.indices.copy(), ids.indptr.copy()
        self.n_values = r.size

    def values(self, A: np.ndarray, B: np.ndarray, G: np.ndarray) -> np.ndarray:
        """A's CSC data from the blocks A (N, nx, nx), B (N, nx, nu), G (N, M, 3)."""
        vals = np.concatenate([np.ones(self.nx), A.ravel(), B.ravel(), -np.ones(self.N * self.nx),
                               np.ones(self.N * self.nu), G.ravel(), np.ones(2 * self.N * self.M)])
        return vals[self.perm]

    def matrix(self, data: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((data, self.A_indices, self.A_indptr), shape=(self.n_con, self.n_var))

    def cost(self, Q: np.ndarray, R: np.ndarray, QN: np.ndarray, slack_weight: float = 0.0) -> sp.csc_matrix:
        """Upper triangle of blkdiag(Q .. Q, Q_N, R .. R, w_s I) with QN's full upper triangle kept in
        the pattern (explicit zeros stay, so Px updates keep the same structure)."""
        blocks = [Q] * self.N + [QN] + [R] * self.N
        if self.M:
            blocks.append(np.eye(self.N * self.M) * slack_weight)
        rows, cols, vals = [], [], []
        offset = 0
        for blk in blocks:
            n = blk.shape[0]
            r, c = np.triu_indices(n)
            keep = (blk[r, c] != 0) | (blk is QN) | (r == c)
            rows.append(offset + r[keep])
            cols.append(offset + c[keep])
            vals.append(blk[r, c][keep])
            offset += n
        r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        ids = sp.coo_matrix((np.arange(1, r.size + 1, dtype=float), (r, c)), shape=(self.n_var, self.n_var)).tocsc()
        ids.sort_indices()
        perm = ids.data.astype(int) - 1
        return sp.csc_matrix((v[perm], ids.indices, ids.indptr), shape=(self.n_var, self.n_var))

    def shift(self, z: np.ndarray) -> np.ndarray:
        """The plan one step later: stages move forward, the last one repeats."""
        nx, nu, N, M = self.nx, self.nu, self.N, self.M
        xs = z[: self.u0].reshape(N + 1, nx)
        us = z[self.u0:self.s0].reshape(N, nu)
        ss = z[self.s0:].reshape(N, M)
        return np.concatenate([np.vstack([xs[1:], xs[-1:]]).ravel(), np.vstack([us[1:], us[-1:]]).ravel(),
                               np.vstack([ss[1:], ss[-1:]]).ravel()])

    def shift_duals(self, y: np.ndarray) -> np.ndarray:
        out = y.copy()
        for start, width in ((self.rows_dyn, self.nx), (self.rows_inp, self.nu), (self.rows_keep, self.M),
                             (self.rows_slack, self.M)):
            if width == 0:
                continue
            blk = y[start: start + self.N * width].reshape(self.N, width)
            out[start: start + self.N * width] = np.vstack([blk[1:], blk[-1:]]).ravel()
        return out

    def states(self, z: np.ndarray) -> np.ndarray:
        return z[: self.u0].reshape(self.N + 1, self.nx)

    def inputs(self, z: np.ndarray) -> np.ndarray:
        return z[self.u0:self.s0].reshape(self.N, self.nu)

    def slacks(self, z: np.ndarray) -> np.ndarray:
        return z[self.s0:].reshape(self.N, self.M)

    def linear_cost(self, slack_penalty: float) -> np.ndarray:
        """q: the L1 penalty on the keep-out slacks (they are >= 0), zero elsewhere."""
        q = np.zeros(self.n_var)
        q[self.s0:] = slack_penalty
        return q


@register_controller("ltv-mpc")
class LTVMPC(Controller):
    """LTV-MPC on OSQP. Settings: the common ones of :func:`tracking_problem` plus ``horizon`` (10)
    , ``osqp`` (a dict of OSQP settings merged over :data:`DEFAULT_OSQP`; ``time_limit`` [s]
    makes over-long solves report "timeout"), ``max_time`` (the real-time guard: OSQP's
    ``time_limit`` unless ``osqp`` gives one) and ``keepout_margin`` (the linearised keep-outs ask
    for h >= margin instead of h >= 0: room for the linearisation and OSQP's tolerance)."""

    name = "ltv-mpc"

    def __init__(self, system, *, horizon: int = 10, osqp: dict | None = None, keepout_margin: float = 0.02,
                 slack_penalty: float = SLACK_PENALTY, slack_max: float = SLACK_MAX, max_time: float | None = None,
                 **settings):
        if int(horizon) < 1:
            raise InputError("horizon", horizon, "must be >= 1 stage")
        if not (np.isfinite(keepout_margin) and keepout_margin >= 0):
            raise InputError("keepout_margin", keepout_margin, "must be a finite value >= 0")
        if not (np.isfinite(slack_penalty) and slack_penalty > 0):
            raise InputError("slack_penalty", slack_penalty, "must be a finite value > 0")
        if not (slack_max >= 0):
            raise InputError("slack_max", slack_max, "must be >= 0 (0: hard keep-outs, inf: no cap)")
        self.keepout_margin = float(keepout_margin)
        self.slack_penalty, self.slack_max = float(slack_penalty), float(slack_max)
        self.problem = tracking_problem(system, **settings)
        self.dt = self.problem.dt
        self.N = int(horizon)
        p = self.problem
        self.layout = SparseQPLayout(p.nx, p.nu, self.N, len(p.keepouts), p.keepouts.position)
        if max_time is not None and not (np.isfinite(max_time) and max_time > 0):
            raise InputError("max_time", max_time, "a positive number of seconds, or None")
        # max_time: the wall-clock guard (realtime.py), OSQP's own time_limit unless osqp= sets one
        self.osqp_settings = {**DEFAULT_OSQP, **({"time_limit": float(max_time)} if max_time else {}), **(osqp or {})}
        self.solver = None
        self.grid = None
        self._QN = None
        self._plan = None          # (z, y, step index) of the last solved QP
        self._lin = None

    # ------------------------------------------------------------------ reference
    def reset(self, reference, x0=None) -> None:
        p = self.problem
        grid = sample_on_grid(reference, p.dt, tail=self.N)
        A, B, g = grid.linearize(p.model)
        self._lin = (A, B, g)
        self.grid = grid
        self._plan = None
        n = reference.x.shape[1]
        if n != p.nx:
            raise InputError("reference.x", reference.x.shape, f"need {p.nx} state columns")
        end = len(grid.xs) - 1 - self.N
        self._final = p.terminal_lqr(grid.xs[end], grid.us[end])
        QN = p.weights.QN if p.weights.QN is not None else self._final.S
        self._setup_or_update_cost(QN)

    def _setup_or_update_cost(self, QN: np.ndarray) -> None:
        p, L = self.problem, self.layout
        P = L.cost(p.weights.Q, p.weights.R, QN, SLACK_WEIGHT * self.slack_penalty)
        if self.solver is None:
            k0 = 0
            Ax, l, u = self._constraints(k0, self.grid.xs[0], None)
            self.solver = osqp.OSQP()
            self.solver.setup(P, L.linear_cost(self.slack_penalty), L.matrix(Ax), l, u, **self.osqp_settings)
            self._P = P
        elif not np.array_equal(QN, self._QN):
            self.solver.update(Px=P.data)
            self._P = P
        self._QN = QN

    # ------------------------------------------------------------------ QP data
    def _constraints(self, k: int, x: np.ndarray, p_bar: np.ndarray | None, t: float | None = None):
        """(A's CSC data, l, u) of the QP at grid stage k for the measured state x."""
        p, L, N = self.problem, self.layout, self.N
        A_all, B_all, g_all = self._lin
        idx = np.minimum(np.arange(k, k + N), A_all.shape[0] - 1)
        xr, ur = self.grid.window(k, N)
        lo, hi = np.empty(L.n_con), np.empty(L.n_con)
        lo[:p.nx] = hi[:p.nx] = x - xr[0]
        lo[L.rows_dyn:L.rows_inp] = hi[L.rows_dyn:L.rows_inp] = -g_all[idx].ravel()
        lo[L.rows_inp:L.rows_keep] = np.maximum(p.inputs.lower - ur, -INF).ravel()
        hi[L.rows_inp:L.rows_keep] = np.minimum(p.inputs.upper - ur, INF).ravel()
        G = np.zeros((N, L.M, L.pos.size))
        if L.M:
            p_ref = p.keepouts.positions(xr[1:])
            pb = p_ref if p_bar is None else p_bar
            t0 = self.grid.t0 + k * self.dt if t is None else t
            h, G, q = p.keepouts.supporting_halfspaces(pb, t0 + self.dt * np.arange(1, N + 1), self.keepout_margin)
            lo[L.rows_keep:L.rows_slack] = (self.keepout_margin - h
                                            - np.einsum("nmi,nmi->nm", G, p_ref[:, None, :] - q)).ravel()
            hi[L.rows_keep:L.rows_slack] = INF
            lo[L.rows_slack:] = 0.0
            hi[L.rows_slack:] = min(self.slack_max, INF)
        return L.values(A_all[idx], B_all[idx], G), lo, hi

    def qp(self, t: float, x) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray, np.ndarray]:
        """The QP (P upper triangle, q, A, l, u) that :meth:`step` would solve now (for checks)."""
        x = as_array(x, "x", (self.problem.nx,))
        k = self.grid.index(t)
        Ax, l, u = self._constraints(k, x, self._predicted_positions(k), t)
        return self._P, self.layout.linear_cost(self.slack_penalty), self.layout.matrix(Ax), l, u

    def _predicted_positions(self, k: int) -> np.ndarray | None:
        """Positions of stages 1..N of the previous plan shifted to stage k (None on the first step)."""
        if self._plan is None or not len(self.problem.keepouts):
            return None
        z, _, k_prev = self._plan
        shift = k - k_prev
        if shift < 0 or shift > self.N:
            return None
        xs = self.layout.states(z)
        xr, _ = self.grid.window(k_prev, self.N)
        plan = xr + xs                                      # absolute predicted states of the old plan
        idx = np.minimum(np.arange(1, self.N + 1) + shift, self.N)
        return self.problem.keepouts.positions(plan[idx])

    # ------------------------------------------------------------------ the step
    def step(self, t: float, x) -> tuple[np.ndarray, StepInfo]:
        if self.grid is None:
            raise RuntimeError("LTVMPC.step before reset(reference, x0)")
        start = time.perf_counter()
        p, L = self.problem, self.layout
        x = as_array(x, "x", (p.nx,))
        k = self.grid.index(t)
        Ax, lo, hi = self._constraints(k, x, self._predicted_positions(k), t)
        self.solver.update(Ax=Ax, l=lo, u=hi)
        if self._plan is not None and 0 <= k - self._plan[2] <= 1:
            z, y, _ = self._plan
            if k - self._plan[2] == 1:
                z, y = L.shift(z), L.shift_duals(y)
            self.solver.warm_start(x=z, y=y)
        prepared = time.perf_counter()
        res = self.solver.solve(raise_error=False)
        done = time.perf_counter()
        info = StepInfo(iterations=int(res.info.iter),
                        timings={"prepare": prepared - start, "qp": done - prepared})
        status = res.info.status_val
        solved = status in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        xr, ur = self.grid.window(k, self.N)
        if solved:
            if status == osqp.SolverStatus.OSQP_SOLVED_INACCURATE:
                info.flags.append("inaccurate")
            self._plan = (res.x.copy(), res.y.copy(), k)
            if L.M:
                info.constraints["max_slack"] = float(L.slacks(res.x).max())
            u = ur[0] + L.inputs(res.x)[0]
            info.predicted_states = xr + L.states(res.x)
            info.planned_inputs = p.inputs.clip(ur + L.inputs(res.x))
        else:
            u = self._fallback(k, x, info, res.info.status)
            info.status = "timeout" if status == osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED else "fallback"
            if info.status == "timeout":
                info.flags.append("time_guard")
        if len(p.keepouts):
            times = t + self.dt * np.arange(self.N + 1)
            pred = info.predicted_states if info.predicted_states is not None else xr
            info.constraints["keepout_now"] = p.keepouts.min_value(x, t)
            info.constraints["min_keepout"] = p.keepouts.min_value(pred[1:], times[1:])
        info.solve_time = time.perf_counter() - start
        return u, info

    def step_failed(self, t: float, x, kind: str) -> tuple[np.ndarray, StepInfo]:
        """The step as if OSQP had failed with ``kind`` ("nan", "timeout", "infeasible"; fault
        injection, :mod:`.faults`): no solve, the fallback below."""
        start = time.perf_counter()
        x = as_array(x, "x", (self.problem.nx,))
        k = self.grid.index(t)
        info = StepInfo(status="timeout" if kind == "timeout" else "fallback", flags=[f"injected_{kind}"])
        u = self._fallback(k, x, info, f"injected {kind}")
        info.solve_time = time.perf_counter() - start
        return u, info

    def _fallback(self, k: int, x: np.ndarray, info: StepInfo, why: str) -> np.ndarray:
        """The rest of the previous plan if it still covers stage k, else the terminal LQR gain."""
        info.flags.append("qp_" + str(why).replace(" ", "_"))
        info.message = f"OSQP: {why}"
        xr, ur = self.grid.window(k, self.N)
        if self._plan is not None:
            z, _, k_prev = self._plan
            j = k - k_prev
            if 0 < j < self.N:
                info.flags.append("previous_plan")
                _, ur_prev = self.grid.window(k_prev, self.N)
                info.planned_inputs = self.problem.inputs.clip(ur_prev[j:] + self.layout.inputs(z)[j:])
                return info.planned_inputs[0].copy()
        info.flags.append("lqr_gain")
        return self.problem.inputs.clip(ur[0] + self._final.K @ (x - xr[0]))
