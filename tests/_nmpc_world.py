"""A small nonlinear MPC world for the control tests: a 3-D point mass with quadratic drag, one
keep-out on its way, 1 N input limits (and the same mass carrying a payload)."""
import casadi as ca
import numpy as np

from ompl_lqr.model.limits import ActuatorLimits
from ompl_lqr.model.system import DynamicsFunction
from ompl_lqr.scene.ellipsoid import EllipsoidSet

DRAG = 0.3
KEEP = EllipsoidSet.from_semi_axes([[1.0, 0.05, 0.0]], [0.3, 0.3, 0.3])
LIMITS = ActuatorLimits.symmetric([1.0, 1.0, 1.0])


def drag_dynamics() -> ca.Function:
    """A nonlinear 3-D point mass: p'' = u - c |v| v (quadratic drag, |v| smoothed at 0)."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    v = x[3:]
    return ca.Function("f", [x, u], [ca.vertcat(v, u - DRAG * ca.sqrt(ca.sumsqr(v) + 1e-4) * v)])


def massive_dynamics() -> ca.Function:
    """The drag point mass carrying a payload m [kg] on a 1 kg body: p'' = u / (1 + m) - c |v| v."""
    x, u, m = ca.SX.sym("x", 6), ca.SX.sym("u", 3), ca.SX.sym("m")
    v = x[3:]
    return ca.Function("f", [x, u, m], [ca.vertcat(v, u / (1 + m) - DRAG * ca.sqrt(ca.sumsqr(v) + 1e-4) * v)])


def drag_plant() -> DynamicsFunction:
    f = drag_dynamics()
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    jac = ca.Function("f_jac", [x, u], [ca.jacobian(f(x, u), x), ca.jacobian(f(x, u), u)])
    # (jacobians passed explicitly: DynamicsFunction names its own CasADi Jacobian 'jac', which
    # CasADi 3.8 rejects as a reserved name)
    return DynamicsFunction(f, 6, 3, jacobians=lambda xv, uv: tuple(np.asarray(m) for m in jac(xv, uv)),
                            name="drag_point")
