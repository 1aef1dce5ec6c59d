"""Real-time iteration (one Gauss-Newton SQP step per control step) without ``sqpmethod``.

CasADi's ``sqpmethod`` with ``max_iter=1`` evaluates the constraint Jacobian twice per call (before
the QP and again at the new iterate, for its convergence test) and runs a line-search evaluation;
the constraint Jacobian through the MX graph is most of the non-QP time (nmpc-timings.md).
:class:`RtiSolver` does the one iteration by hand on the multiple-shooting NLP of
:func:`~.ocp.multiple_shooting`:

    g, J, grad f at the warm start w    ONE mapped call of the step and its own Jacobian Function
                                        (a compiled step's jac_F) over the N stages; keep-outs and
                                        cost gradient written out in MX; J's nonzeros gathered from
                                        [-A_k, -B_k, keep-out gradients, 1] by an index map built
                                        once (no AD through the NLP graph)
    dw = argmin 1/2 dw' H dw + grad f' dw   s.t.  lbg - g <= J dw <= ubg - g,  lbx - w <= dw <= ubx - w
    w+ = w + dw, g(w+)                  (H: the constant Gauss-Newton Hessian; g at w+ so the
                                        reported gaps are the real ones)

The QP is HPIPM through ``casadi.conic`` on the sparsity of the NLP's constraint Jacobian (the
same structure detection as ``sqpmethod``'s, so the same QP and the same inputs); its multipliers
are the NLP's. All of it is one CasADi Function (:attr:`RtiSolver.iteration`) evaluated through
``Function.buffer()`` on preallocated numpy arrays: converting a numpy vector to a DM costs ~0.1 us
per element here, ~0.2 ms per step for w, p and the multipliers, more than the arithmetic.
It is called like an ``nlpsol`` (``S(x0=, p=, lbx=, ..., lam_g0=, lam_x0=)``, ``S.stats()``: the
QP's status), so :class:`~.nmpc.NonlinearMPC` uses it as solver ``"rti"``.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..errors import InputError
from .ocp import Nlp, _Symbols, gauss_newton_hessian

HPIPM_RTI = {"iter_max": 20, "mode": "speed"}


class RtiSolver:
    """One real-time iteration per call on a multiple-shooting :class:`~.ocp.Nlp` (step (x, u));
    ``hpipm``: options merged into :data:`HPIPM_RTI`. The bounds and multipliers passed to a call
    are copied into the buffer, the results copied out (callers may keep them)."""

    def __init__(self, nlp: Nlp, hpipm: dict | None = None):
        if nlp.kind != "ms":
            raise InputError("formulation", nlp.kind, "RTI needs the multiple-shooting formulation")
        spec = nlp.spec
        if spec.n_theta:
            raise InputError("step", spec.step, "RTI needs a step (x, u) -> x_next without model parameters")
        self.nlp = nlp
        N, nx, nu = spec.N, spec.nx, spec.nu
        x, u = ca.MX.sym("x", nx), ca.MX.sym("u", nu)
        y = spec.step(x, u)
        # the step's own Jacobian Function (a compiled step's jac_F; AD through the MX call costs 20x)
        A, B = spec.step.jacobian()(x, u, y)
        stage = ca.Function("rti_stage", [x, u], [y, A, B])
        self._J_sp = ca.jacobian_sparsity(nlp.nlp["g"], nlp.nlp["x"])
        sym = _Symbols(spec)
        w = ca.MX.sym("w", nlp.n_var)
        bounds = [ca.MX.sym(name, n) for name, n in
                  (("lbx", nlp.n_var), ("ubx", nlp.n_var), ("lbg", nlp.n_con), ("ubg", nlp.n_con))]
        g, J, grad = self._linearization(w, sym, stage.map(N))
        # (w, p) -> (g, dg/dw, grad f): the linearisation alone (for checks against the NLP's AD)
        self.linearize = ca.Function("rti_linearize", [w, sym.p], [g, J, grad], ["w", "p"], ["g", "J", "grad_f"])
        lbx, ubx, lbg, ubg = bounds
        self.H = ca.DM(gauss_newton_hessian(nlp)(np.zeros(nlp.n_var), np.zeros(spec.n_param), 1.0,
                                                 np.zeros(nlp.n_con)))
        opts = {"hpipm": {**HPIPM_RTI, **(hpipm or {})}, "error_on_fail": False, "print_problem": False}
        self.qp = ca.conic("rti_qp", "hpipm", {"h": self.H.sparsity(), "a": self._J_sp}, opts)
        lam_g0, lam_x0 = ca.MX.sym("lam_g0", nlp.n_con), ca.MX.sym("lam_x0", nlp.n_var)
        qp = self.qp(h=self.H, g=grad, a=J, lba=lbg - g, uba=ubg - g, lbx=lbx - w, ubx=ubx - w,
                     lam_a0=lam_g0, lam_x0=lam_x0)
        w_new = w + qp["x"]
        g_new = self._linearization(w_new, sym, spec.step.map(N))
        # the whole iteration is one Function, evaluated through a buffer on numpy arrays: no
        # numpy <-> DM conversions (its stats() are the QP's)
        self.iteration = ca.Function("rti_iteration", [w, sym.p, *bounds, lam_g0, lam_x0],
                                     [w_new, g_new, qp["lam_a"], qp["lam_x"], qp["cost"]],
                                     ["x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_g0", "lam_x0"],
                                     ["x", "g", "lam_g", "lam_x", "f"])
        self._args = [np.zeros(self.iteration.nnz_in(i)) for i in range(self.iteration.n_in())]
        self._res = [np.zeros(self.iteration.nnz_out(i)) for i in range(self.iteration.n_out())]
        self._buffer, self._evaluate = self.iteration.buffer()
        for i, arr in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._res):
            self._buffer.set_res(i, memoryview(arr))
        self._stats: dict = {}

    def _linearization(self, w, sym, stages):
        """g(w) and, when ``stages`` also returns the step Jacobians, J(w) on the NLP's sparsity and
        grad f(w): the NLP's constraints and cost (:func:`~.ocp.multiple_shooting`) written out."""
        nlp, spec = self.nlp, self.nlp.spec
        N, nx, nu, M = spec.N, spec.nx, spec.nu, spec.n_obstacles
        X = ca.reshape(w[nlp.x_index.ravel().tolist()], nx, N + 1)     # column k: x_k
        U = ca.reshape(w[nlp.u_index.ravel().tolist()], nu, N)
        out = stages(X[:, :N], U)
        out = out if isinstance(out, (list, tuple)) else [out]
        pos = X[list(spec.positions), 1:]
        values, grads = [], []
        for j in range(M):
            e = pos - sym.C[:, list(range(j, M * N, M))]                 # (d, N): stages 1..N
            pe = sym.P[j] @ e
            values.append(ca.sum1(e * pe))
            grads.append(pe + sym.P[j].T @ e)
        keep = ca.vertcat(*values) if M else ca.MX(0, N)                # (M, N)
        # g's entries in the order [gaps (col-major (nx, N)), x_0 - x0bar, keep-outs (M, N) col-major]
        g = ca.vertcat(ca.vec(X[:, 1:] - out[0]), X[:, 0] - sym.x0, ca.vec(keep))[self._g_order().tolist()]
        if len(out) == 1:
            return g
        J_src = ca.vertcat(-ca.vec(out[1]), -ca.vec(out[2]),
                           *(ca.vec(gj) for gj in grads), ca.DM.ones(1), ca.DM.zeros(1))
        J = ca.MX(self._J_sp, J_src[self._J_order().tolist()])
        Q2, R2, P2 = (ca.DM(2 * m) for m in (spec.Q, spec.R, spec.P_N))
        grad_src = ca.vertcat(ca.vec(R2 @ (U - sym.Ur)), ca.vec(Q2 @ (X[:, 1:N] - sym.Xr[:, 1:N])),
                              P2 @ (X[:, N] - sym.Xr[:, N]), ca.DM.zeros(1))
        return g, J, grad_src[self._grad_order().tolist()]

    def _g_order(self) -> np.ndarray:
        """Position in the source vector of :meth:`_linearization` of every constraint row."""
        nlp, spec = self.nlp, self.nlp.spec
        N, nx, M = spec.N, spec.nx, spec.n_obstacles
        order = np.empty(nlp.n_con, int)
        order[nlp.gap_rows.ravel()] = np.arange(N * nx)                  # gap_k[i] at k nx + i
        order[self._x0_rows()] = N * nx + np.arange(nx)
        order[nlp.keepout_rows.ravel()] = N * nx + nx + np.arange(N * M)  # (k, j) at k M + j
        return order

    def _x0_rows(self) -> np.ndarray:
        nlp = self.nlp
        return np.setdiff1d(np.arange(nlp.n_con), np.r_[nlp.gap_rows.ravel(), nlp.keepout_rows.ravel()])

    def _J_order(self) -> np.ndarray:
        """Position in the source vector [vec A (nx, N nx), vec B (nx, N nu), keep-out gradients
        (obstacle j: vec (d, N)), 1, 0] of every nonzero of the constraint Jacobian."""
        nlp, spec = self.nlp, self.nlp.spec
        N, nx, nu, d, M = spec.N, spec.nx, spec.nu, spec.dim, spec.n_obstacles
        n_a, n_b = N * nx * nx, N * nx * nu
        one = n_a + n_b + M * N * d
        label = np.full((nlp.n_con, nlp.n_var), one + 1)                # structural zeros -> 0
        i, j = np.arange(nx)[:, None], np.arange(nx)[None, :]
        for k in range(N):
            rows = nlp.gap_rows[k]
            label[np.ix_(rows, nlp.x_index[k])] = (k * nx + j) * nx + i
            label[np.ix_(rows, nlp.u_index[k])] = n_a + (k * nu + np.arange(nu)[None, :]) * nx + i
            label[rows, nlp.x_index[k + 1]] = one
        label[self._x0_rows(), nlp.x_index[0]] = one
        pos = np.array(spec.positions)
        for k in range(N):
            for o in range(M):
                label[nlp.keepout_rows[k, o], nlp.x_index[k + 1][pos]] = n_a + n_b + (o * N + k) * d + np.arange(d)
        rows, cols = self._J_sp.get_triplet()
        return label[np.asarray(rows), np.asarray(cols)]

    def _grad_order(self) -> np.ndarray:
        """Position in [vec 2R (U - Ur), vec 2Q (X_1..N-1 - Xr), 2P_N (x_N - r_N), 0] of every variable."""
        nlp, spec = self.nlp, self.nlp.spec
        N, nx, nu = spec.N, spec.nx, spec.nu
        order = np.empty(nlp.n_var, int)
        order[nlp.u_index.ravel()] = np.arange(N * nu)
        order[nlp.x_index[1:].ravel()] = N * nu + np.arange(N * nx)
        order[nlp.x_index[0]] = N * nu + N * nx                         # the stage-0 state is fixed
        return order

    # ------------------------------------------------------------------ one iteration
    def __call__(self, *, x0, p, lbx, ubx, lbg, ubg, lam_g0=None, lam_x0=None) -> dict:
        start = time.perf_counter()
        for arr, value in zip(self._args, (x0, p, lbx, ubx, lbg, ubg, lam_g0, lam_x0)):
            if value is None:
                arr[:] = 0.0
            else:
                arr[:] = np.ravel(value)
        self._evaluate()
        if self._buffer.ret():
            raise RuntimeError(f"rti_iteration: evaluation failed (return code {self._buffer.ret()})")
        qp_stats = self._buffer.stats()
        self._stats = {"success": bool(qp_stats.get("success", False)),
                       "return_status": str(qp_stats.get("return_status", "")),
                       "iter_count": 1, "qp_iterations": int(qp_stats.get("iter_count", 0) or 0),
                       "t_wall_QP": float(qp_stats.get("t_wall_solver", 0.0)),
                       "t_wall_total": time.perf_counter() - start}
        w_new, g_new, lam_g, lam_x, cost = (arr.copy() for arr in self._res)
        return {"x": w_new, "g": g_new, "lam_g": lam_g, "lam_x": lam_x, "f": float(cost[0])}

    def stats(self) -> dict:
        return dict(self._stats)
