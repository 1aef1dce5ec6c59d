"""Nonlinear MPC (paper, 'Nonlinear MPC using PANOC'): the problem of :mod:`.ocp` solved by CasADi.

Registered controllers (``make_controller(name, robot, **settings)``), :data:`VARIANTS`: name ->
(formulation, solver back-end of :mod:`.nmpc_solvers`); the prediction model is
:mod:`.step_function`'s. ``nmpc``: single shooting, PANOC + ALM on the ``alpaqa`` package's compiled
problem (:mod:`.panoc`; box -> the set U PANOC projects on, keep-outs -> ALM, inputs scaled by the
Gauss-Newton Hessian's diagonal), falling back to ``nmpc-alpaqa-plugin`` (CasADi's plugin) without
a compiler or with ``compiled=False``; ``nmpc-ipopt`` (single shooting, exact Hessian, the bench
baseline); multiple shooting: ``nmpc-ms`` (sqpmethod + HPIPM, Gauss-Newton), ``nmpc-rti`` (one
Gauss-Newton step per control step by hand, :mod:`.rti`), ``nmpc-rti-sqpmethod`` (the same through
sqpmethod), ``nmpc-ms-ipopt``, ``nmpc-ms-fatrop``.

Settings (docs/nmpc.md lists them): the common ones of :func:`~.base.tracking_problem` (``dt``,
``weights``, ``limits``, ``keepouts``), ``horizon`` (Np, 10), the prediction model's (``compiled``,
``cache_dir``, ``step`` / ``dynamics`` for systems that are not robots, :mod:`.step_function`),
``joint_setpoint`` (arm joint targets tracked in the same problem; default the reference's joint
rows), the solver's (``solver`` / ``formulation`` overrides, ``tol``, ``max_time`` [s] (a longer
step is a "timeout"), ``max_iter``, ``solver_options``, ``panoc_scaling``: :mod:`.nmpc_solvers`),
``max_keepouts`` (slots for :meth:`NonlinearMPC.set_keepouts`), ``keepout_margin`` (0.01: h >= 1.01,
so solver tolerances never let the plant touch an ellipsoid), ``accept_inexact`` (an iterate
stopped at the iteration limit that meets the constraints to ``feasibility_tol`` is used, flagged
"inexact").

Warm start: the previous solution shifted by one stage (last stage repeated) and its multipliers.
On a failure (solver status, non-finite result, constraint violation) or a time-out the step uses the
previous plan shifted by one more stage (flag "shifted_plan"); once the plan is used up, the LQR law
about the reference, u = u_ref + K (x - x_ref) (flag "lqr"). The status says which. ``max_time``:
the wall-clock guard of :mod:`.realtime` (docs/nmpc.md); :meth:`step_failed`: the failure path on
purpose (fault injection, :mod:`.faults`).
"""
from __future__ import annotations

import logging
import time

import numpy as np

from ..errors import InputError, ModelError
from ..lqr import dlqr
from ..validation import as_array
from .base import Controller, StepInfo, register_controller, tracking_problem
from .nmpc_solvers import (AlpaqaPlugin, BackendUnavailable, Fatrop, Ipopt, Panoc, Rti, RtiSqpmethod,
                           SolverSettings, SqpHpipm, iteration_count, make_backend)
from .ocp import Nlp, OcpSpec, multiple_shooting, padded_centers, padded_shapes, single_shooting
from .reference import check_timed, full_state_reference, sample_on_grid
from .step_function import PredictionModel, library_name

log = logging.getLogger(__name__)

# name -> (formulation, solver back-end)
VARIANTS = {
    "nmpc": ("ss", Panoc),
    "nmpc-alpaqa-plugin": ("ss", AlpaqaPlugin),
    "nmpc-ipopt": ("ss", Ipopt),
    "nmpc-ms": ("ms", SqpHpipm),
    "nmpc-rti": ("ms", Rti),
    "nmpc-rti-sqpmethod": ("ms", RtiSqpmethod),
    "nmpc-ms-ipopt": ("ms", Ipopt),
    "nmpc-ms-fatrop": ("ms", Fatrop),
}
FORMULATIONS = {"ss": single_shooting, "ms": multiple_shooting}


# ---------------------------------------------------------------------------- the controller
class NonlinearMPC(Controller):
    """Nonlinear MPC of :mod:`.ocp` (see the module doc for variants and settings): the tracking
    problem, a formulation, a solver back-end (:attr:`backend`) and the step Function."""

    def __init__(self, system, *, name: str = "nmpc", formulation: str | None = None,
                 solver: str | None = None, horizon: int = 10, dt: float = 0.1, weights=None,
                 limits=None, keepouts=None, compiled="auto", cache_dir=None, step=None, dynamics=None,
                 joint_setpoint=None, tol: float | None = None, max_time: float | None = None,
                 max_iter: int | None = None, solver_options: dict | None = None,
                 accept_inexact: bool = True, feasibility_tol: float = 1e-4,
                 keepout_margin: float = 0.01, max_keepouts: int | None = None, panoc_scaling: bool = True,
                 **common):
        default_form, default_backend = VARIANTS.get(name, VARIANTS["nmpc"])
        self.name = name
        self.formulation = formulation or default_form
        if self.formulation not in FORMULATIONS:
            raise InputError("formulation", self.formulation, "expected 'ss' (single) or 'ms' (multiple shooting)")
        if int(horizon) < 1:
            raise InputError("horizon", horizon, "the prediction horizon must be >= 1 step")
        if max_time is not None and not (np.isfinite(max_time) and max_time > 0):
            raise InputError("max_time", max_time, "a positive number of seconds, or None")
        settings = SolverSettings(tol=tol, max_iter=max_iter, max_time=max_time, options=solver_options or {},
                                  scaling=bool(panoc_scaling), label=name, cache_dir=cache_dir,
                                  problem_name=library_name(system))
        self.backend = make_backend(solver, settings) if solver is not None else default_backend(settings)
        self._check_formulation()
        kw = {} if limits is None else {"limits": limits}
        self.problem = tracking_problem(system, dt=dt, weights=weights, keepouts=keepouts, **kw, **common)
        self.system = system
        self.dt = float(dt)
        self.N = int(horizon)
        self.max_time = max_time
        self.accept_inexact = bool(accept_inexact)
        self.feasibility_tol = float(feasibility_tol)
        self.keepout_margin = float(keepout_margin)
        self.joint_setpoint = None if joint_setpoint is None else as_array(joint_setpoint, "joint_setpoint")
        if not self.backend.usable(compiled):
            log.warning("%s: %s needs its compiled problem (compiled=%r, compiler/alpaqa missing): using %s",
                        name, self.backend.name, compiled, self.backend.fallback)
            self.backend = self.backend.fallback_backend()
            self._check_formulation()
        self.keepout_slots = max(len(self.problem.keepouts), int(max_keepouts or 0))
        self.model = PredictionModel.build(system, self.dt, self.backend, self.formulation, step=step,
                                           dynamics=dynamics, compiled=compiled, cache_dir=cache_dir)
        self.compiled, self.payload_is_parameter = self.model.compiled, self.model.payload_is_parameter
        self.chart_is_parameter = self.model.chart_is_parameter
        F = self.model.F
        if (F.size1_in(0), F.size1_in(1)) != (self.problem.nx, self.problem.nu):
            raise ModelError(f"step Function is ({F.size1_in(0)}, {F.size1_in(1)}), the system "
                             f"({self.problem.nx}, {self.problem.nu})")
        self._solvers: dict[bytes, tuple] = {}
        self.nlp: Nlp | None = None

    @property
    def solver(self) -> str:
        """The back-end's name (``alpaqa``, ``ipopt``, ...; see :mod:`.nmpc_solvers`)."""
        return self.backend.name

    def _check_formulation(self) -> None:
        if self.formulation not in self.backend.formulations:
            raise InputError("solver", self.backend.name, self.backend.formulation_error)

    # ------------------------------------------------------------------ the prediction model
    def set_payload(self, mass: float) -> None:
        """Fly with ``mass`` kg at the end-effector from the next :meth:`reset` on (no rebuild: the
        payload is a parameter of the compiled problem). Only when :attr:`payload_is_parameter`."""
        if not self.payload_is_parameter:
            raise InputError("payload", mass, f"{self.name} ({self.solver}) has the payload built into its "
                             "model: build a controller for the new payload")
        self.model.set_payload(mass)

    # ------------------------------------------------------------------ set-up per reference
    def reset(self, reference, x0) -> None:
        """Set up for ``reference`` (a payload-parameter controller reads ``robot.payload`` here)."""
        check_timed(reference)
        if self.payload_is_parameter and hasattr(self.system, "payload"):
            self.set_payload(self.system.payload)
        self.model.follow_chart(self.system, f"{self.name} ({self.solver})")   # so3: a mission leg's chart
        if hasattr(self.system, "layout"):
            reference = full_state_reference(reference, self.system, self.joint_setpoint)
        self.grid = sample_on_grid(reference, self.dt, tail=self.N)
        self._terminal_weight()
        self.w = None
        self.lam_g = np.zeros(self.nlp.n_con)
        self.lam_x = np.zeros(self.nlp.n_var)
        self.plan = None          # (N, nu) inputs of the last accepted solution, from the current stage
        self.plan_age = 0
        self.last_solution = None

    def _terminal_weight(self) -> None:
        """LQR about the reference's end (the fallback law, and P_N from its DARE) and the solver
        for that P_N (a parameter of the compiled PANOC problem: no compile)."""
        x_end, u_end = self.grid.xs[-1], self.grid.us[-1]
        A, B = (np.asarray(m) for m in self.model.jacobians(x_end, u_end))
        W = self.problem.weights
        # cost x'Qx + u'Ru = 2 x (1/2 x'Qx + ...): dlqr's S is the terminal weight on the same scale
        self.lqr = dlqr(A, B, W.Q, W.R)
        QN = W.QN if W.QN is not None else self.lqr.S
        self._QN = np.ascontiguousarray(QN)
        key = self._QN.tobytes()
        if key not in self._solvers:
            self._solvers[key] = self._build(QN)
        else:   # a solver built for an earlier reference: its scaling must not depend on that history
            self.backend.rescale(self._solvers[key][1], self._solvers[key][0], QN, self._scaling_point)
        self.nlp, self.S, self._shift_w, self._shift_g = self._solvers[key]

    def _build(self, QN):
        """(nlp, solver, warm-start shifts) for the terminal weight QN; a back-end that cannot
        build (a failed alpaqa compile) hands over to its fallback, which solves the same NLP."""
        inputs = self.problem.inputs
        rows = tuple(range(self.problem.nx))[self.problem.keepouts.position]
        W = self.problem.weights
        spec = OcpSpec(self.model.nlp_step, self.N, W.Q, W.R, QN, inputs.lower, inputs.upper, rows, self._shapes(),
                       self.keepout_margin)
        nlp = FORMULATIONS[self.formulation](spec)
        try:
            nlp, S = self.backend.build(nlp, QN, self._scaling_point)
        except BackendUnavailable as exc:
            log.warning("%s: building the %s solver failed (%s): using %s", self.name, self.backend.name, exc,
                        self.backend.fallback)
            self.backend = self.backend.fallback_backend()   # (with the interpreted step: slower, still correct)
            nlp, S = self.backend.build(nlp, QN, self._scaling_point)
        return nlp, S, nlp.shift_variables(), nlp.shift_constraints()

    def _scaling_point(self, nlp) -> tuple[np.ndarray, np.ndarray]:
        """(w, p) at the reference's first window, inputs clipped to U: where PANOC's variable
        scaling is taken."""
        Xr, Ur = self.grid.window(0, self.N)
        M = self.keepout_slots
        par = nlp.spec.parameter(Xr[0], Xr, Ur, np.zeros((self.N, M, 3)), np.zeros((M, 3, 3)), self._theta(nlp))
        return self.problem.inputs.clip(Ur).ravel(), par

    # ------------------------------------------------------------------ keep-outs
    def set_keepouts(self, keepouts) -> None:
        """Swap the keep-outs (an EllipsoidSet, a scene's keep-outs, or None) without rebuilding the
        solver while they fit the preallocated slots (``max_keepouts``, default: the number given at
        construction); unused slots hold far-away dummy spheres. More keep-outs than slots rebuild
        the solvers once (logged) and raise the slot count. Centres and shapes are NLP parameters,
        so new positions, shapes and motions all take effect at the next step; the keep-out
        multipliers of the warm start are reset."""
        from .constraints import EllipsoidConstraints

        position = self.problem.keepouts.position
        if hasattr(keepouts, "as_ellipsoids"):
            keepouts = keepouts.as_ellipsoids()
        keep = keepouts if isinstance(keepouts, EllipsoidConstraints) else EllipsoidConstraints(keepouts, position)
        self.problem.keepouts = keep
        if len(keep) > self.keepout_slots:
            log.info("%s: %d keep-outs > %d slots: rebuilding the solver", self.name, len(keep), self.keepout_slots)
            self.keepout_slots = len(keep)
            self._solvers.clear()
            self.backend.reset()
            if self.nlp is not None:
                QN = self._QN
                self._solvers[QN.tobytes()] = self._build(QN)
                self.nlp, self.S, self._shift_w, self._shift_g = self._solvers[QN.tobytes()]
                self.w = None
                self.lam_g = np.zeros(self.nlp.n_con)
                self.lam_x = np.zeros(self.nlp.n_var)
            return
        if self.nlp is not None:
            self.lam_g[self.nlp.keepout_rows.ravel()] = 0.0

    def _shapes(self) -> np.ndarray:
        """(slots, 3, 3) shape matrices: the keep-outs', then the dummies' (:func:`~.ocp.padded_shapes`)."""
        keep = self.problem.keepouts
        return padded_shapes(keep.ellipsoids.P if len(keep) else np.zeros((0, 3, 3)), self.keepout_slots)

    # ------------------------------------------------------------------ one step
    def parameter(self, t: float, x: np.ndarray) -> np.ndarray:
        """The NLP parameter at time ``t``: state, reference window, keep-out centres per stage and
        shapes (padded with dummies to the slot count)."""
        k = self.grid.index(t)
        Xr, Ur = self.grid.window(k, self.N)
        keep = self.problem.keepouts
        if len(keep):
            times = t + self.dt * np.arange(1, self.N + 1)
            moving = getattr(keep.ellipsoids, "has_motion", False)
            centers = np.asarray(keep.ellipsoids.centers_at(times if moving else None, self.N)).reshape(self.N, -1, 3)
        else:
            centers = np.zeros((self.N, 0, 3))
        centers = padded_centers(centers, self.keepout_slots, x[keep.position])
        return self.nlp.spec.parameter(x, Xr, Ur, centers, self._shapes(), self._theta(self.nlp)), Xr, Ur

    def _theta(self, nlp) -> np.ndarray | None:
        """The step's model parameters: the payload (and so3 chart centre) when they are."""
        return self.model.theta if nlp.spec.n_theta else None

    def initial_guess(self, x: np.ndarray, Xr: np.ndarray, Ur: np.ndarray) -> np.ndarray:
        """Shifted previous solution, else the reference (inputs clipped to U)."""
        nlp = self.nlp
        if self.w is not None:
            w = self.w[self._shift_w]
        else:
            w = np.zeros(nlp.n_var)
            w[nlp.u_index.ravel()] = self.problem.inputs.clip(Ur).ravel()
            if nlp.x_index is not None:
                w[nlp.x_index.ravel()] = Xr.ravel()
        if nlp.x_index is not None:
            w[nlp.x_index[0]] = x
        return w

    def step(self, t: float, x) -> tuple[np.ndarray, StepInfo]:
        if self.nlp is None:
            raise InputError("controller", self.name, "call reset(reference, x0) before step()")
        entered = time.perf_counter()
        x = as_array(x, "x", (self.problem.nx,))
        u, info = self._step(t, x)
        # solve_time: the whole step (parameters, warm start, solver, bookkeeping), not only the solver
        info.solve_time = time.perf_counter() - entered
        return u, info

    def _step(self, t: float, x: np.ndarray) -> tuple[np.ndarray, StepInfo]:
        p, Xr, Ur = self.parameter(t, x)
        w0 = self.initial_guess(x, Xr, Ur)
        lam_g0, lam_x0 = self.lam_g[self._shift_g], self.lam_x[self._shift_w]
        nlp = self.nlp
        start = time.perf_counter()
        try:
            res = self.S(x0=w0, p=p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg,
                         lam_g0=lam_g0, lam_x0=lam_x0)
            error = None
        except RuntimeError as exc:     # CasADi raises on evaluation errors (NaN in the model, ...)
            res, error = None, str(exc).strip().splitlines()[-1]
        elapsed = time.perf_counter() - start
        stats = self.S.stats()
        info = StepInfo(solve_time=elapsed, iterations=iteration_count(stats))
        status_text = str(stats.get("return_status", stats.get("unified_return_status", "")))
        w = None if res is None else np.asarray(res["x"]).ravel()
        if w is not None and np.all(np.isfinite(w)):
            g = np.asarray(res["g"]).ravel()
            violation = nlp.violation(w, g)
            keep = g[nlp.keepout_rows.ravel()] - 1.0
            info.constraints = {"violation": violation,
                                "min_keepout": float(keep.min()) if keep.size else float("inf")}
            if nlp.gap_rows is not None:
                info.constraints["max_gap"] = float(np.abs(g[nlp.gap_rows.ravel()]).max())
        else:
            violation = np.inf
        converged = bool(stats.get("success", False))
        usable = np.isfinite(violation) and not any(word in status_text.lower() for word in ("infeas", "fail"))
        if self.backend.one_iteration:
            # one SQP iteration never "converges": its iterate is the answer, the gaps close over
            # the next steps (they are reported in constraints["max_gap"])
            accepted = usable
        else:
            feasible = violation <= max(self.feasibility_tol, 10 * self.backend.tol)
            accepted = usable and feasible and (converged or self.accept_inexact)
            if accepted and not converged:
                info.flags.append("inexact")
        # the guard: the solver's own clock stopped it (its iterate may do), or one without a clock ran late
        stopped_on_time = any(word in status_text.lower() for word in ("maxtime", "walltime", "time_limit"))
        timed_out = stopped_on_time or (self.max_time is not None and elapsed > self.max_time)
        info.message = error or status_text
        if timed_out:
            info.flags.append("time_guard")
        if accepted and (not timed_out or stopped_on_time):
            self._accept(w, res)
            u = w[nlp.u_index[0]]
            info.predicted_states = self._predicted(w, x)
            if timed_out:
                info.status = "timeout"
                info.flags.append("best_iterate")
            info.planned_inputs = self.problem.inputs.clip(self.plan)
            return self.problem.inputs.clip(u), info
        info.status = "timeout" if timed_out else "fallback"
        if error:
            info.flags.append("exception")
        elif not timed_out:
            info.flags.append("solver_failed" if not converged else "infeasible_solution")
        return self._fallback(t, x, Xr, Ur, info)

    def step_failed(self, t: float, x, kind: str) -> tuple[np.ndarray, StepInfo]:
        """The step as if the solver had failed with ``kind`` ("nan", "timeout", "infeasible"; fault
        injection, :mod:`.faults`): no solve, the controller's own failure path (shifted plan, LQR)."""
        entered = time.perf_counter()
        x = as_array(x, "x", (self.problem.nx,))
        _, Xr, Ur = self.parameter(t, x)
        info = StepInfo(status="timeout" if kind == "timeout" else "fallback", flags=[f"injected_{kind}"],
                        message=f"injected solver fault: {kind}")
        u, info = self._fallback(t, x, Xr, Ur, info)
        info.solve_time = time.perf_counter() - entered
        return u, info

    def _accept(self, w, res):
        self.w = w
        self.lam_g = np.asarray(res["lam_g"]).ravel()
        self.lam_x = np.asarray(res["lam_x"]).ravel()
        self.plan = w[self.nlp.u_index].copy()
        self.plan_age = 0
        self.last_solution = w

    def _fallback(self, t, x, Xr, Ur, info):
        """The previous plan shifted by one more stage, else LQR about the reference."""
        self.plan_age += 1
        if self.plan is not None and self.plan_age < self.N:
            u = self.plan[self.plan_age]
            info.flags.append("shifted_plan")
            info.planned_inputs = self.problem.inputs.clip(self.plan[self.plan_age:])
            # warm-start the next step from the same (shifted) plan, not the failed iterate
            self.w = self.w[self._shift_w]
            self.lam_g = self.lam_g[self._shift_g]
            self.lam_x = self.lam_x[self._shift_w]
        else:
            u = Ur[0] + self.lqr.K @ (x - Xr[0])
            info.flags.append("lqr")
            self.w = None
            self.lam_g = np.zeros(self.nlp.n_con)
            self.lam_x = np.zeros(self.nlp.n_var)
        log.debug("%s t=%.2f: %s (%s), using %s", self.name, t, info.status, info.message, info.flags[-1])
        return self.problem.inputs.clip(np.asarray(u, float)), info

    def _predicted(self, w, x) -> np.ndarray:
        nlp = self.nlp
        if nlp.x_index is not None:
            return w[nlp.x_index].copy()
        xs = [x]
        for u in w[nlp.u_index]:
            xs.append(np.asarray(self.model.F(xs[-1], u)).ravel())
        return np.array(xs)

    def solve(self, t: float, x) -> np.ndarray:
        """One step's optimal inputs (N, nu) from a cold start (for comparisons and tests)."""
        self.w = None
        self.lam_g[:] = 0
        self.lam_x[:] = 0
        u, info = self.step(t, x)
        if info.status != "ok":
            raise InputError("solve", info.status, f"the solver did not converge ({info.message})")
        return self.plan.copy()


def _factory(name):
    def make(system, **settings):
        return NonlinearMPC(system, name=name, **settings)
    make.__name__ = f"make_{name.replace('-', '_')}"
    return make


for _name in VARIANTS:
    register_controller(_name)(_factory(_name))
