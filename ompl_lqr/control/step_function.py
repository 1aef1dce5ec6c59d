"""The nonlinear MPC's prediction model: the RK4 step as a CasADi Function, optionally compiled.

* :func:`rk4_function`: one RK4 step of a continuous CasADi Function (the arithmetic of
  :func:`ompl_lqr.model.discretize.rk4_step`, here on CasADi symbols).
* :func:`payload_step` / :func:`fix_theta`: the robot's step with its model parameters an input
  (the end-effector payload; an so3 robot's chart centre too: one compiled PANOC problem for every
  payload and chart), and that step at one value of them.
* :func:`derivative_functions`: the step with the derivative Functions ``casadi.external`` looks up,
  so a compiled step carries its own derivatives.
* :func:`step_function`: the step for a system (explicit step, RK4 of explicit dynamics, or the
  robot's symbolic model), compiled to C through :mod:`ompl_lqr.model.codegen`'s cache on request.
* :class:`PredictionModel`: the step a nonlinear MPC predicts with, at the current payload, and
  the step its NLP is built on (the payload an input when the solver back-end takes it).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import InputError, ModelError
from ..model.discretize import rk4_step
from ..model.symbolic import theta_value


def rk4_function(dynamics: ca.Function, h: float) -> ca.Function:
    """One RK4 step of length ``h`` of a continuous CasADi Function (x, u) -> x_dot, or of
    (x, u, theta) -> x_dot with model parameters theta (then the step is (x, u, theta) -> x_next)."""
    nx, nu = dynamics.size1_in(0), dynamics.size1_in(1)
    x, u = ca.MX.sym("x", nx), ca.MX.sym("u", nu)
    theta = [ca.MX.sym("theta", dynamics.size1_in(2))] if dynamics.n_in() == 3 else []
    x_next = rk4_step(lambda xk, uk: dynamics(xk, uk, *theta), x, u, h)   # the arithmetic numpy uses too
    return ca.Function("F", [x, u, *theta], [x_next], ["x", "u", "theta"][:2 + len(theta)], ["xnext"])


def payload_step(system, dt: float) -> ca.Function:
    """The robot's RK4 step (x, u, theta) -> x_next (SX) with its model parameters an input
    (:attr:`~ompl_lqr.model.symbolic.SymbolicModel.f_theta`: theta = [payload [kg]], and for an so3
    robot [payload, vec(chart centre)]): one compiled problem for every payload and chart."""
    from ..model.symbolic import SymbolicModel

    return rk4_function(SymbolicModel.from_robot(system).f_theta, dt).expand()


def model_parameters(system, payload: float | None = None) -> np.ndarray:
    """theta of :func:`payload_step` for ``system`` now (its payload, or ``payload``; its chart centre)."""
    payload = float(getattr(system, "payload", 0.0)) if payload is None else float(payload)
    so3 = getattr(system, "attitude_form", "euler") == "so3"
    return theta_value(payload, system.chart_centre if so3 else None)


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


def library_name(system) -> str:
    """``nmpc_<system name>``, made of identifier characters: the stem of compiled libraries."""
    return "nmpc_" + "".join(c if c.isalnum() else "_" for c in str(getattr(system, "name", "system")))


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
        funs = codegen.compile_functions(derivative_functions(F, jac, order), name=f"{library_name(system)}_d{order}",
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


class PredictionModel:
    """``F`` (x, u) -> x_next at the current ``payload`` (and so3 ``chart_centre``) and its Jacobians
    (predictions, the LQR fallback); ``nlp_step``: the Function the NLP is built on (``F``, or the
    (x, u, theta) step when :attr:`payload_is_parameter`, theta = :attr:`theta`); ``compiled``:
    whether the solver runs compiled code. ``chart_centre``: an so3 robot's chart the step is in
    (None: no chart), a parameter of ``step_theta`` when :attr:`chart_is_parameter`."""

    def __init__(self, F: ca.Function, compiled: bool, step_theta: ca.Function | None = None, payload: float = 0.0,
                 chart_centre=None, chart_is_parameter: bool = False):
        self.compiled = bool(compiled)
        self.step_theta = step_theta
        self.payload = float(payload)
        self.chart_centre = None if chart_centre is None else np.array(chart_centre, dtype=float)
        self.chart_is_parameter = bool(chart_is_parameter) and chart_centre is not None
        self._set(F)

    @property
    def payload_is_parameter(self) -> bool:
        return self.step_theta is not None

    @property
    def theta(self) -> np.ndarray:
        """The step's model parameters now: [payload] or [payload, vec(chart centre)]."""
        return theta_value(self.payload, self.chart_centre if self.chart_is_parameter else None)

    @property
    def nlp_step(self) -> ca.Function:
        return self.step_theta if self.step_theta is not None else self.F

    @classmethod
    def build(cls, system, dt: float, backend, formulation: str, *, step=None, dynamics=None, compiled="auto",
              cache_dir=None) -> "PredictionModel":
        """The model for a solver ``backend`` (:mod:`.nmpc_solvers`). The payload is an input of the
        step for a back-end that takes model parameters when the given Function is (x, u, payload),
        and on a robot for PANOC by default (one compiled problem for every payload; the
        controller's reset() reads robot.payload); every other back-end bakes it into its step."""
        given = step if step is not None else dynamics
        with_theta = isinstance(given, ca.Function) and given.n_in() == 3
        as_parameter = ((with_theta and backend.model_parameters)
                        or (backend.payload_for_robots and given is None and hasattr(system, "pin_model")))
        if with_theta and not as_parameter:
            raise InputError("dynamics" if step is None else "step", given,
                             f"a (x, u, payload) Function needs a PANOC solver (nmpc), not {backend.name}")
        payload = float(getattr(system, "payload", 0.0))
        robot_so3 = given is None and getattr(system, "attitude_form", "euler") == "so3"
        chart = system.chart_centre if robot_so3 else None
        if not as_parameter:
            F, is_compiled = step_function(system, dt, step=step, dynamics=dynamics,
                                           compiled=False if backend.compiles_problem else compiled,
                                           cache_dir=cache_dir, order=backend.step_order(formulation))
            # alpaqa compiles the whole problem (cost, constraints, gradients) itself
            return cls(F, is_compiled or backend.compiles_problem, payload=payload, chart_centre=chart)
        if step is not None:
            theta_step = step
        elif dynamics is not None:
            theta_step = rk4_function(dynamics, dt).expand()
        else:
            theta_step = payload_step(system, dt)
        theta = model_parameters(system, payload) if robot_so3 else payload
        return cls(fix_theta(theta_step, theta), backend.compiles_problem, theta_step, payload, chart, robot_so3)

    def _set(self, F: ca.Function) -> None:
        self.F = F
        x, u = ca.MX.sym("x", F.size1_in(0)), ca.MX.sym("u", F.size1_in(1))
        y = F(x, u)
        self.jacobians = ca.Function("F_AB", [x, u], [ca.jacobian(y, x), ca.jacobian(y, u)])

    def set_payload(self, mass: float) -> None:
        """The step at ``mass`` kg of payload (only when the payload is a parameter)."""
        if not self.payload_is_parameter:
            raise InputError("payload", mass, "the payload is built into this model's step")
        mass = float(mass)
        if not (np.isfinite(mass) and mass >= 0):
            raise InputError("payload", mass, "must be a finite mass >= 0 kg")
        if mass != self.payload:
            self.payload = mass
            self._set(fix_theta(self.step_theta, self.theta))

    def follow_chart(self, system, label: str = "the prediction model") -> None:
        """Put the step in ``system``'s so3 chart (a robot re-centred per mission leg): a parameter
        is set; a chart built in raises ModelError once the robot's has moved (states and references
        would be read in another chart than the model's)."""
        if self.chart_centre is None:
            return
        centre = np.asarray(system.chart_centre, dtype=float)
        if self.chart_is_parameter:
            self.set_chart_centre(centre)
        elif not np.allclose(centre, self.chart_centre, rtol=0.0, atol=1e-12):
            raise ModelError(f"{label}: the robot's so3 chart centre moved since this controller was built, and "
                             "its model has the chart built in: build a new controller (the PANOC nmpc takes the "
                             "chart as a parameter)")

    def set_chart_centre(self, centre) -> None:
        """The step in the so3 chart centred at ``centre`` (only when :attr:`chart_is_parameter`)."""
        if not self.chart_is_parameter:
            raise InputError("chart_centre", np.asarray(centre).tolist(), "the chart is built into this model's step")
        centre = np.asarray(centre, dtype=float)
        if centre.shape != (3, 3) or not np.all(np.isfinite(centre)):
            raise InputError("chart_centre", centre.tolist(), "must be a finite 3x3 rotation matrix")
        if not np.array_equal(centre, self.chart_centre):
            self.chart_centre = centre.copy()
            self._set(fix_theta(self.step_theta, self.theta))
