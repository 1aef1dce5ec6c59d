"""Nonlinear MPC (paper, 'Nonlinear MPC using PANOC'): the problem of :mod:`.ocp` solved by CasADi.

Registered controllers (``make_controller(name, robot, **settings)``):

=================  ==================  ==========================================================
name               formulation         solver
=================  ==================  ==========================================================
``nmpc``           single shooting     PANOC + augmented Lagrangian on the ``alpaqa`` package's compiled
                                       problem (:mod:`.panoc`): box -> the set U PANOC projects on,
                                       keep-outs -> ALM (F1 in C); inputs scaled by the Gauss-Newton
                                       Hessian's diagonal
``nmpc-alpaqa-plugin`` single shooting  the same through CasADi's ``alpaqa`` plugin (slower; the
                                       fallback without a compiler or with ``compiled=False``)
``nmpc-ipopt``     single shooting     ipopt, exact Hessian (the uncompiled baseline of bench-mpc)
``nmpc-ms``        multiple shooting   sqpmethod + HPIPM, constant Gauss-Newton Hessian
``nmpc-rti``       multiple shooting   one Gauss-Newton step per control step by hand (:mod:`.rti`), HPIPM
``nmpc-rti-sqpmethod`` multiple shooting the same through sqpmethod (max_iter 1)
``nmpc-ms-ipopt``  multiple shooting   ipopt with the Gauss-Newton Hessian
``nmpc-ms-fatrop`` multiple shooting   fatrop (structure detection)
=================  ==================  ==========================================================

Settings (besides the common ones of :func:`~.base.tracking_problem`: ``dt``, ``weights``,
``limits``, ``keepouts``): ``horizon`` (Np, 10), ``compiled`` ("auto" | True | False: the RK4 step
and its Jacobian compiled to C through :mod:`ompl_lqr.model.codegen`'s disk cache; "auto" compiles
when a C compiler exists), ``step`` (a CasADi Function (x, u) -> x_next of length dt, for systems
that are not robots) or ``dynamics`` (a CasADi Function (x, u) -> x_dot, RK4 is built from it),
``joint_setpoint`` (arm joint targets tracked in the same problem: pi/4 to grasp, 0 to retract;
default: the reference's joint rows), ``tol``, ``max_time`` [s] (a step that takes longer is
a "timeout"), ``max_iter``, ``solver_options`` (dict merged into the CasADi options),
``max_keepouts`` (keep-out slots for :meth:`NonlinearMPC.set_keepouts`),
``keepout_margin`` (0.01: keep-outs enforced as (p-c)'P(p-c) >= 1.01, so solver tolerances
never let the plant touch an ellipsoid), ``accept_inexact`` (True: an iterate that stopped at the iteration limit but meets the constraints
to ``feasibility_tol`` is used and flagged "inexact").

Warm start: the previous solution shifted by one stage (last stage repeated) and its multipliers.
On a failure (solver status, non-finite result, constraint violation) or a time-out the step uses the
previous plan shifted by one more stage (flag "shifted_plan"); once the plan is used up, the LQR law
about the reference, u = u_ref + K (x - x_ref) (flag "lqr"). The status says which.
"""
from __future__ import annotations

import copy
import logging
import subprocess
import time

import casadi as ca
import numpy as np

from ..validation import as_array
from ..errors import InputError, ModelError
from ..lqr import dlqr
from .base import Controller, StepInfo, register_controller, tracking_problem
from .ocp import Nlp, OcpSpec, gauss_newton_hessian, multiple_shooting, single_shooting
from .reference import check_timed, full_state_reference, sample_on_grid

log = logging.getLogger(__name__)

# name -> (formulation, solver)
VARIANTS = {
    "nmpc": ("ss", "alpaqa"),
    "nmpc-alpaqa-plugin": ("ss", "alpaqa-plugin"),
    "nmpc-ipopt": ("ss", "ipopt"),
    "nmpc-ms": ("ms", "sqp"),
    "nmpc-rti": ("ms", "rti"),
    "nmpc-rti-sqpmethod": ("ms", "rti-sqpmethod"),
    "nmpc-ms-ipopt": ("ms", "ipopt"),
    "nmpc-ms-fatrop": ("ms", "fatrop"),
}
DEFAULT_TOL = {"alpaqa": 1e-2, "alpaqa-plugin": 1e-3, "ipopt": 1e-6, "sqp": 1e-4, "rti": 1e-6,
               "rti-sqpmethod": 1e-6, "fatrop": 1e-6}
# Padding obstacles (set_keepouts with fewer keep-outs than slots): a sphere of radius DUMMY_RADIUS
# whose centre sits 2 radii from the measured position at every step, so h = (p-c)'P(p-c) stays
# ~4 >= 1 over the horizon with a gradient of ~4 / DUMMY_RADIUS: inactive and harmless to scaling.
DUMMY_RADIUS = 100.0


# ---------------------------------------------------------------------------- the step Function
def rk4_function(dynamics: ca.Function, h: float) -> ca.Function:
    """One RK4 step of length ``h`` of a continuous CasADi Function (x, u) -> x_dot, or of
    (x, u, theta) -> x_dot with model parameters theta (then the step is (x, u, theta) -> x_next)."""
    nx, nu = dynamics.size1_in(0), dynamics.size1_in(1)
    x, u = ca.MX.sym("x", nx), ca.MX.sym("u", nu)
    theta = [ca.MX.sym("theta", dynamics.size1_in(2))] if dynamics.n_in() == 3 else []
    k1 = dynamics(x, u, *theta)
    k2 = dynamics(x + h / 2 * k1, u, *theta)
    k3 = dynamics(x + h / 2 * k2, u, *theta)
    k4 = dynamics(x + h * k3, u, *theta)
    return ca.Function("F", [x, u, *theta], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                       ["x", "u", "theta"][:2 + len(theta)], ["xnext"])


def payload_step(system, dt: float) -> ca.Function:
    """The robot's RK4 step (x, u, payload) -> x_next (SX) with the end-effector payload [kg] an
    input (:attr:`~ompl_lqr.model.symbolic.SymbolicModel.f_payload`): one compiled problem for every payload."""
    from ..model.symbolic import SymbolicModel

    return rk4_function(SymbolicModel.from_robot(system).f_payload, dt).expand()


def fix_theta(step: ca.Function, theta) -> ca.Function:
    """The step (x, u) -> x_next of a step (x, u, theta) at the value ``theta`` (SX)."""
    x, u = ca.SX.sym("x", step.size1_in(0)), ca.SX.sym("u", step.size1_in(1))
    return ca.Function("F", [x, u], [step(x, u, ca.DM(np.atleast_1d(theta)))], ["x", "u"], ["xnext"])


def derivative_functions(step: ca.Function, jacobians: ca.Function | None = None,
                         order: int = 2) -> list[ca.Function]:
    """The step and the derivative Functions under the names ``casadi.external`` looks for, so a
    compiled step carries its own derivatives: ``jac_F`` (``jacobians`` if given, e.g. the symbolic
    model's variational RK4), ``fwd1_F``, ``adj1_F`` (first order), ``fwd1_adj1_F`` and ``adj1_fwd1_F``
    (Hessian-vector products, which the alpaqa plugin builds). ``jac_adj1_F`` (the full second-order Jacobian) is
    left out: 6.6 MB of C for the robot, a minute of gcc; without it CasADi goes through fwd1_adj1_F."""
    nx, nu = step.size1_in(0), step.size1_in(1)
    x, u, out = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("out", nx)
    F = ca.Function("F", [x, u], [step(x, u)], ["x", "u"], ["xnext"])
    if jacobians is None:
        jac = F.jacobian()
    else:
        A, B = jacobians(x, u)
        jac = ca.Function("jac_F", [x, u, out], [A, B], ["x", "u", "out_xnext"], ["jac_xnext_x", "jac_xnext_u"])
    if order < 2:
        # only jac_F: CasADi then takes every first derivative from it (faster for SQP than
        # forward/adjoint sweeps through fwd1_F / adj1_F)
        return [F, jac]
    fwd, adj = F.forward(1), F.reverse(1)
    return [F, jac, fwd, adj, adj.forward(1), fwd.reverse(1)]


def step_function(system, dt: float, *, step=None, dynamics=None, compiled="auto",
                  cache_dir=None, order: int = 2) -> tuple[ca.Function, bool]:
    """The RK4 step Function for ``system`` and whether it is compiled.

    Order: an explicit ``step``; RK4 of an explicit ``dynamics``; the robot's symbolic model
    (:class:`~ompl_lqr.model.symbolic.SymbolicModel`, from the URDF). ``order``: the derivative
    order the compiled library carries (1: Jacobian only, for Gauss-Newton SQP). Interpreted steps are expanded
    to one small SX Function (fast to evaluate, still called once per stage).
    """
    from ..model import codegen

    jac = None
    if step is not None:
        if not isinstance(step, ca.Function):
            raise InputError("step", type(step).__name__, "expected a CasADi Function (x, u) -> x_next")
        F = step
    elif dynamics is not None:
        if not isinstance(dynamics, ca.Function):
            raise InputError("dynamics", type(dynamics).__name__, "expected a CasADi Function (x, u) -> x_dot")
        F = rk4_function(dynamics, dt)
    elif hasattr(system, "pin_model"):
        from ..model.symbolic import SymbolicModel

        sym = SymbolicModel.from_robot(system)
        F, jac = sym.rk4(dt), sym.rk4_jacobians(dt)
    else:
        raise InputError("system", type(system).__name__,
                         "nonlinear MPC needs CasADi dynamics: pass step= or dynamics= (CasADi Functions), "
                         "or a RobotModel")
    if compiled not in ("auto", True, False):
        raise InputError("compiled", compiled, "expected 'auto', True or False")
    if compiled == "auto":
        compiled = codegen.find_compiler() is not None
    if compiled and not codegen.is_compiled(F):
        name = "nmpc_" + "".join(c if c.isalnum() else "_" for c in str(getattr(system, "name", "system")))
        funs = codegen.compile_functions(derivative_functions(F, jac, order), name=f"{name}_d{order}",
                                         cache_dir=cache_dir)
        if codegen.is_compiled(funs[0]):
            return funs[0], True
        compiled = False
    if not codegen.is_compiled(F) and F.is_a("MXFunction"):
        try:
            F = F.expand()
        except RuntimeError:   # not expandable (calls an external): keep the MX Function
            pass
    return F, codegen.is_compiled(F)


# ---------------------------------------------------------------------------- solver options
def _merge(base: dict, extra: dict | None) -> dict:
    out = copy.deepcopy(base)
    for key, value in (extra or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


_QUIET = {"print_time": False, "record_time": True}


def solver_options(solver: str, problem: Nlp, *, tol: float, max_iter: int | None,
                   max_time: float | None) -> tuple[str, dict]:
    """(CasADi plugin, options) for one of the solvers of :data:`VARIANTS` (nmpc-timings.md)."""
    if solver == "alpaqa-plugin":
        alm = {"tolerance": tol, "dual_tolerance": tol, "max_iter": max_iter or 100}
        panoc = {"max_iter": 2000}
        if max_time is not None:
            alm["max_time"] = float(max_time)
        return "alpaqa", {**_QUIET, "alpaqa": {"alm": alm, "panoc": panoc, "lbfgs": {"memory": 50}}}
    if solver == "ipopt":
        opts = {**_QUIET, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": tol,
                "ipopt.linear_solver": "mumps", "ipopt.max_iter": max_iter or 100,
                "ipopt.acceptable_tol": max(tol, 1e-4), "ipopt.acceptable_iter": 3}
        if max_time is not None:
            opts["ipopt.max_wall_time"] = float(max_time)
        if problem.kind == "ms":
            opts["hess_lag"] = gauss_newton_hessian(problem, upper=True)
        return "ipopt", opts
    if solver == "fatrop":
        return "fatrop", {**_QUIET, "structure_detection": "auto", "debug": False,
                          "equality": [bool(e) for e in (problem.lbg == problem.ubg)],
                          "fatrop.print_level": 0, "fatrop.tol": tol, "fatrop.max_iter": max_iter or 200}
    if solver in ("sqp", "rti", "rti-sqpmethod"):
        rti = solver != "sqp"
        # SQP: speed mode and tol 1e-4 measured 25 % faster than robust / 1e-6, inputs within 1e-6
        hpipm = {"iter_max": 20, "mode": "speed"} if rti else {"iter_max": 100, "mode": "speed"}
        opts = {**_QUIET, "qpsol": "hpipm", "qpsol_options": {"hpipm": hpipm, "error_on_fail": False},
                "hess_lag": gauss_newton_hessian(problem), "tol_pr": tol, "tol_du": tol,
                "max_iter": 1 if rti else (max_iter or 50),
                "print_header": False, "print_iteration": False, "print_status": False}
        if rti:
            opts["min_iter"] = 1
        return "sqpmethod", opts
    raise InputError("solver", solver, f"expected one of {sorted(DEFAULT_TOL)}")


def _iterations(stats: dict) -> int:
    for key in ("iter_count", "n_call_nlp_grad_psi"):
        if key in stats:
            return int(stats[key])
    return 0


# ---------------------------------------------------------------------------- the controller
class NonlinearMPC(Controller):
    """Nonlinear MPC of :mod:`.ocp` (see the module doc for variants and settings)."""

    def __init__(self, system, *, name: str = "nmpc", formulation: str | None = None,
                 solver: str | None = None, horizon: int = 10, dt: float = 0.1, weights=None,
                 limits=None, keepouts=None, compiled="auto", cache_dir=None, step=None, dynamics=None,
                 joint_setpoint=None, tol: float | None = None, max_time: float | None = None,
                 max_iter: int | None = None, solver_options: dict | None = None,
                 accept_inexact: bool = True, feasibility_tol: float = 1e-4,
                 keepout_margin: float = 0.01, max_keepouts: int | None = None, panoc_scaling: bool = True,
                 **common):
        default_form, default_solver = VARIANTS.get(name, ("ss", "alpaqa"))
        self.name = name
        self.formulation = formulation or default_form
        self.solver = solver or default_solver
        if self.formulation not in ("ss", "ms"):
            raise InputError("formulation", self.formulation, "expected 'ss' (single) or 'ms' (multiple shooting)")
        if self.solver in ("sqp", "rti", "rti-sqpmethod", "fatrop") and self.formulation != "ms":
            raise InputError("solver", self.solver, "HPIPM / fatrop need the multiple-shooting formulation")
        if int(horizon) < 1:
            raise InputError("horizon", horizon, "the prediction horizon must be >= 1 step")
        if max_time is not None and not (np.isfinite(max_time) and max_time > 0):
            raise InputError("max_time", max_time, "a positive number of seconds, or None")
        kw = {} if limits is None else {"limits": limits}
        self.problem = tracking_problem(system, dt=dt, weights=weights, keepouts=keepouts, **kw, **common)
        self.system = system
        self.dt = float(dt)
        self.N = int(horizon)
        self.tol = float(tol if tol is not None else DEFAULT_TOL[self.solver])
        self.max_time, self.max_iter = max_time, max_iter
        self.extra_options = solver_options or {}
        self.accept_inexact = bool(accept_inexact)
        self.feasibility_tol = float(feasibility_tol)
        self.keepout_margin = float(keepout_margin)
        self.joint_setpoint = None if joint_setpoint is None else as_array(joint_setpoint, "joint_setpoint")
        if self.solver == "alpaqa" and not _alpaqa_usable(compiled):
            log.warning("%s: alpaqa needs its compiled problem (compiled=%r, compiler/alpaqa missing): "
                        "using CasADi's alpaqa plugin", name, compiled)
            self.solver = "alpaqa-plugin"
        self.cache_dir = cache_dir
        self.panoc_scaling = bool(panoc_scaling)
        self.keepout_slots = max(len(self.problem.keepouts), int(max_keepouts or 0))
        self._panoc = None
        if self.solver in ("alpaqa", "alpaqa-plugin") and self.formulation != "ss":
            raise InputError("solver", self.solver, "PANOC takes the single-shooting formulation")
        # alpaqa on a robot (or on a given step / dynamics (x, u, payload)): the payload is an input
        # of the step and a parameter of the one compiled problem (reset() reads robot.payload);
        # every other solver has it baked into its step
        given = step if step is not None else dynamics
        with_theta = isinstance(given, ca.Function) and given.n_in() == 3
        self.payload_is_parameter = ((with_theta and self.solver in ("alpaqa", "alpaqa-plugin"))
                                     or (self.solver == "alpaqa" and given is None and hasattr(system, "pin_model")))
        if with_theta and not self.payload_is_parameter:
            raise InputError("dynamics" if step is None else "step", given,
                             f"a (x, u, payload) Function needs a PANOC solver (nmpc), not {self.solver}")
        self.payload = float(getattr(system, "payload", 0.0))
        self._F_theta = None
        if self.payload_is_parameter:
            if step is not None:
                self._F_theta = step
            elif dynamics is not None:
                self._F_theta = rk4_function(dynamics, self.dt).expand()
            else:
                self._F_theta = payload_step(system, self.dt)
            F = fix_theta(self._F_theta, self.payload)
        else:
            F, self.compiled = step_function(system, self.dt, step=step, dynamics=dynamics,
                                             compiled=False if self.solver == "alpaqa" else compiled,
                                             cache_dir=cache_dir,
                                             order=1 if self.solver in ("sqp", "rti", "rti-sqpmethod", "fatrop") or
                                             (self.solver == "ipopt" and self.formulation == "ms") else 2)
        if self.solver == "alpaqa":
            self.compiled = True        # alpaqa compiles the whole problem (cost, constraints, gradients)
        if (F.size1_in(0), F.size1_in(1)) != (self.problem.nx, self.problem.nu):
            raise ModelError(f"step Function is ({F.size1_in(0)}, {F.size1_in(1)}), the system "
                             f"({self.problem.nx}, {self.problem.nu})")
        self._set_step(F)
        self._solvers: dict[bytes, tuple] = {}
        self.nlp: Nlp | None = None

    def _set_step(self, F: ca.Function) -> None:
        """The step (x, u) -> x_next at the current payload (predictions, LQR) and its Jacobians."""
        self.F = F
        x, u = ca.MX.sym("x", self.problem.nx), ca.MX.sym("u", self.problem.nu)
        y = F(x, u)
        self._jac = ca.Function("F_AB", [x, u], [ca.jacobian(y, x), ca.jacobian(y, u)])

    def set_payload(self, mass: float) -> None:
        """Fly with ``mass`` kg at the end-effector from the next :meth:`reset` on (no rebuild: the
        payload is a parameter of the compiled problem). Only when :attr:`payload_is_parameter`."""
        if not self.payload_is_parameter:
            raise InputError("payload", mass, f"{self.name} ({self.solver}) has the payload built into its "
                             "model: build a controller for the new payload")
        mass = float(mass)
        if not (np.isfinite(mass) and mass >= 0):
            raise InputError("payload", mass, "must be a finite mass >= 0 kg")
        if mass != self.payload:
            self.payload = mass
            self._set_step(fix_theta(self._F_theta, mass))

    # ------------------------------------------------------------------ set-up per reference
    def reset(self, reference, x0) -> None:
        """Set up for ``reference`` (a payload-parameter controller reads ``robot.payload`` here)."""
        check_timed(reference)
        if self.payload_is_parameter and hasattr(self.system, "payload"):
            self.set_payload(self.system.payload)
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
        A, B = (np.asarray(m) for m in self._jac(x_end, u_end))
        W = self.problem.weights
        # cost x'Qx + u'Ru = 2 x (1/2 x'Qx + ...): dlqr's S is the terminal weight on the same scale
        self.lqr = dlqr(A, B, W.Q, W.R)
        QN = W.QN if W.QN is not None else self.lqr.S
        self._QN = np.ascontiguousarray(QN)
        key = self._QN.tobytes()
        if key not in self._solvers:
            self._solvers[key] = self._build(QN)
        self.nlp, self.S, self._shift_w, self._shift_g = self._solvers[key]

    def _build(self, QN):
        inputs = self.problem.inputs
        keep = self.problem.keepouts
        shapes = self._shapes()
        rows = tuple(range(self.problem.nx))[keep.position]
        W = self.problem.weights
        step = self._F_theta if self.payload_is_parameter else self.F
        spec = OcpSpec(step, self.N, W.Q, W.R, QN, inputs.lower, inputs.upper, rows, shapes, self.keepout_margin)
        nlp = single_shooting(spec) if self.formulation == "ss" else multiple_shooting(spec)
        if self.solver == "alpaqa":
            try:
                return self._build_panoc(nlp, QN)
            except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
                # no CMake/Ninja, a failed build, a broken cache: the plugin solves the same problem
                log.warning("%s: compiling the alpaqa problem failed (%s): using CasADi's alpaqa plugin",
                            self.name, str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__)
                self.solver = "alpaqa-plugin"      # (with the interpreted step: slower, still correct)
        if self.solver == "rti":
            from .rti import RtiSolver

            hpipm = self.extra_options.get("qpsol_options", {}).get("hpipm")
            # (the whole iteration is one CasADi Function calling the step's jac_F, see rti.py)
            S = RtiSolver(nlp, hpipm)
            return nlp, S, nlp.shift_variables(), nlp.shift_constraints()
        plugin, opts = solver_options(self.solver, nlp, tol=self.tol, max_iter=self.max_iter,
                                      max_time=self.max_time)
        opts = _merge(opts, self.extra_options)
        start = time.perf_counter()
        S = ca.nlpsol(self.name.replace("-", "_") + "_solver", plugin, nlp.nlp, opts)
        log.debug("%s: built %s (%s, %d variables, %d constraints) in %.2f s", self.name, plugin,
                  nlp.kind, nlp.n_var, nlp.n_con, time.perf_counter() - start)
        return nlp, S, nlp.shift_variables(), nlp.shift_constraints()

    def _build_panoc(self, nlp, QN):
        """alpaqa's compiled problem, once per controller: a new terminal weight is a parameter."""
        from .panoc import PanocSolver

        if self._panoc is None:
            start = time.perf_counter()
            opts = {k: v for k, v in self.extra_options.items() if k in ("alm", "panoc", "lbfgs")}
            name = "nmpc_" + "".join(c if c.isalnum() else "_" for c in str(getattr(self.system, "name", "system")))
            self._panoc = (nlp, PanocSolver(nlp, QN, tol=self.tol, max_iter=self.max_iter, max_time=self.max_time,
                                            options=opts, cache_dir=self.cache_dir, name=name))
            log.debug("%s: alpaqa problem ready in %.2f s", self.name, time.perf_counter() - start)
        nlp0, solver = self._panoc
        S = solver.with_terminal_weight(QN)
        if self.panoc_scaling:
            S.set_scaling(self._gauss_newton_scaling(nlp0, QN))
        return nlp0, S, nlp0.shift_variables(), nlp0.shift_constraints()

    def _gauss_newton_scaling(self, nlp, QN) -> np.ndarray:
        """1 / sqrt(diag) of the Gauss-Newton Hessian of the cost (terminal weight QN) at the
        reference's first window: PANOC's variable scaling."""
        if getattr(self, "_hess_diag", None) is None:     # built once per controller (~2 s for the robot)
            w, p = nlp.nlp["x"], nlp.nlp["p"]
            f, weights = nlp.terminal_cost
            self._hess_diag = ca.Function("gn_diag", [w, p, weights], [ca.diag(ca.hessian(f, w)[0])])
        hess = self._hess_diag
        Xr, Ur = self.grid.window(0, self.N)
        M = self.keepout_slots
        par = nlp.spec.parameter(Xr[0], Xr, Ur, np.zeros((self.N, M, 3)), np.zeros((M, 3, 3)), self._theta(nlp))
        w0 = self.problem.inputs.clip(Ur).ravel()
        d = np.asarray(hess(w0, par, nlp.spec.weight_vector(QN))).ravel()
        return 1.0 / np.sqrt(np.maximum(d, 1e-9 * max(d.max(), 1e-12)))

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
            self._panoc = None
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
        """(slots, 3, 3) shape matrices: the keep-outs', then the dummies'."""
        keep = self.problem.keepouts
        real = np.asarray(keep.ellipsoids.P, float).reshape(-1, 3, 3) if len(keep) else np.zeros((0, 3, 3))
        dummy = np.broadcast_to(np.eye(3) / DUMMY_RADIUS**2, (self.keepout_slots - len(keep), 3, 3))
        return np.concatenate([real, dummy])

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
        n_dummy = self.keepout_slots - centers.shape[1]
        if n_dummy:
            far = x[keep.position] + np.array([2 * DUMMY_RADIUS, 0.0, 0.0])
            centers = np.concatenate([centers, np.broadcast_to(far, (self.N, n_dummy, 3))], axis=1)
        return self.nlp.spec.parameter(x, Xr, Ur, centers, self._shapes(), self._theta(self.nlp)), Xr, Ur

    def _theta(self, nlp) -> np.ndarray | None:
        """The step's model parameters: the payload when it is one."""
        return np.array([self.payload]) if nlp.spec.n_theta else None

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
        info = StepInfo(solve_time=elapsed, iterations=_iterations(stats))
        status_text = str(stats.get("return_status", stats.get("unified_return_status", "")))
        w = None if res is None else np.asarray(res["x"]).ravel()
        if w is not None and np.all(np.isfinite(w)):
            g = np.asarray(res["g"]).ravel()
            violation = _violation(w, g, nlp)
            keep = g[nlp.keepout_rows.ravel()] - 1.0
            info.constraints = {"violation": violation,
                                "min_keepout": float(keep.min()) if keep.size else float("inf")}
            if nlp.gap_rows is not None:
                info.constraints["max_gap"] = float(np.abs(g[nlp.gap_rows.ravel()]).max())
        else:
            violation = np.inf
        converged = bool(stats.get("success", False))
        usable = np.isfinite(violation) and not any(word in status_text.lower() for word in ("infeas", "fail"))
        if self.solver in ("rti", "rti-sqpmethod"):
            # one SQP iteration never "converges": its iterate is the answer, the gaps close over
            # the next steps (they are reported in constraints["max_gap"])
            accepted = usable
        else:
            feasible = violation <= max(self.feasibility_tol, 10 * self.tol)
            accepted = usable and feasible and (converged or self.accept_inexact)
            if accepted and not converged:
                info.flags.append("inexact")
        timed_out = self.max_time is not None and elapsed > self.max_time
        info.message = error or status_text
        if accepted and not timed_out:
            self._accept(w, res)
            u = w[nlp.u_index[0]]
            info.predicted_states = self._predicted(w, x)
            return self.problem.inputs.clip(u), info
        info.status = "timeout" if timed_out else "fallback"
        if error:
            info.flags.append("exception")
        elif not timed_out:
            info.flags.append("solver_failed" if not converged else "infeasible_solution")
        return self._fallback(t, x, Xr, Ur, info)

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
            xs.append(np.asarray(self.F(xs[-1], u)).ravel())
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


def _alpaqa_usable(compiled) -> bool:
    from ..model import codegen
    from .panoc import available

    return compiled is not False and codegen.find_compiler() is not None and available()


def _violation(w, g, nlp: Nlp) -> float:
    return float(max(0.0, np.max(nlp.lbg - g, initial=0.0), np.max(g - nlp.ubg, initial=0.0),
                     np.max(nlp.lbx - w, initial=0.0), np.max(w - nlp.ubx, initial=0.0)))


def _factory(name):
    def make(system, **settings):
        return NonlinearMPC(system, name=name, **settings)
    make.__name__ = f"make_{name.replace('-', '_')}"
    return make


for _name in VARIANTS:
    register_controller(_name)(_factory(_name))
