"""Real-time iteration (one Gauss-Newton SQP step per control step) without ``sqpmethod``.

CasADi's ``sqpmethod`` with ``max_iter=1`` evaluates the constraint Jacobian twice per call (before
the QP and again at the new iterate, for its convergence test) and runs a line-search evaluation;
the constraint Jacobian is most of the non-QP time (nmpc-timings.md). :class:`RtiSolver` does the
one iteration by hand on the multiple-shooting NLP of :func:`~.ocp.multiple_shooting`:

    (g, J, grad f) at the warm start w   (one Function call; J through the compiled jac_F)
    dw = argmin 1/2 dw' H dw + grad f' dw   s.t.  lbg - g <= J dw <= ubg - g,  lbx - w <= dw <= ubx - w
    w+ = w + dw                          (H: the constant Gauss-Newton Hessian)

with HPIPM through ``casadi.conic`` (same structure detection as ``sqpmethod``'s). The QP
multipliers are the NLP's; ``g`` is returned at w+ (one more cheap evaluation) so the reported gaps
are the real ones. It is called like an ``nlpsol`` (``S(x0=, p=, lbx=, ..., lam_g0=, lam_x0=)``,
``S.stats()``), so :class:`~.nmpc.NonlinearMPC` uses it as solver ``"rti"``.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..errors import InputError
from .ocp import Nlp, gauss_newton_hessian

HPIPM_RTI = {"iter_max": 20, "mode": "speed"}


class RtiSolver:
    def __init__(self, nlp: Nlp, hpipm: dict | None = None, *, compile_from: Nlp | None = None,
                 cache_dir=None, name: str = "nmpc_rti"):
        """``compile_from``: the same NLP built on the interpreted (SX) step: its linearisation is
        expanded to one SX Function and compiled to C (``ompl_lqr.model.codegen`` cache), which
        removes CasADi's per-node bookkeeping of the MX Jacobian (0.8 -> ~0.1 ms for the robot)."""
        if nlp.kind != "ms":
            raise InputError("formulation", nlp.kind, "RTI needs the multiple-shooting formulation")
        self.linearize, self.constraints = _functions(nlp)
        self.compiled = False
        if compile_from is not None:
            from ..model import codegen

            lin, con = (fn.expand() for fn in _functions(compile_from))
            lin, con = codegen.compile_functions([lin, con], name=name, cache_dir=cache_dir)
            if codegen.is_compiled(lin):
                self.linearize, self.constraints, self.compiled = lin, con, True
        H = gauss_newton_hessian(nlp)
        lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", nlp.n_con)
        self.H = ca.DM(H(np.zeros(nlp.n_var), np.zeros(nlp.spec.n_param), 1.0, np.zeros(nlp.n_con)))
        A_sp = self.linearize.sparsity_out(1)
        opts = {"hpipm": {**HPIPM_RTI, **(hpipm or {})}, "error_on_fail": False, "print_problem": False}
        self.qp = ca.conic("rti_qp", "hpipm", {"h": self.H.sparsity(), "a": A_sp}, opts)
        self._stats: dict = {}

    def __call__(self, *, x0, p, lbx, ubx, lbg, ubg, lam_g0=None, lam_x0=None) -> dict:
        start = time.perf_counter()
        w = np.asarray(x0, float).ravel()
        g, J, grad = self.linearize(w, p)
        g = np.asarray(g).ravel()
        lin = time.perf_counter()
        res = self.qp(h=self.H, g=grad, a=J, lba=lbg - g, uba=ubg - g, lbx=lbx - w, ubx=ubx - w,
                      lam_a0=lam_g0, lam_x0=lam_x0)
        qp_done = time.perf_counter()
        qp_stats = self.qp.stats()
        w_new = w + np.asarray(res["x"]).ravel()
        g_new = np.asarray(self.constraints(w_new, p)).ravel()
        self._stats = {"success": bool(qp_stats.get("success", False)),
                       "return_status": str(qp_stats.get("return_status", "")),
                       "iter_count": 1, "qp_iterations": int(qp_stats.get("iter_count", 0) or 0),
                       "t_wall_linearize": lin - start, "t_wall_QP": qp_done - lin,
                       "t_wall_total": time.perf_counter() - start}
        return {"x": w_new, "g": g_new, "lam_g": np.asarray(res["lam_a"]).ravel(),
                "lam_x": np.asarray(res["lam_x"]).ravel(), "f": float(res["cost"])}

    def stats(self) -> dict:
        return dict(self._stats)


def _functions(nlp: Nlp) -> tuple[ca.Function, ca.Function]:
    """(w, p) -> (g, dg/dw, grad f) and (w, p) -> g."""
    w, p, f, g = nlp.nlp["x"], nlp.nlp["p"], nlp.nlp["f"], nlp.nlp["g"]
    return (ca.Function("rti_linearize", [w, p], [g, ca.jacobian(g, w), ca.gradient(f, w)]),
            ca.Function("rti_g", [w, p], [g]))
