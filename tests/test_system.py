import casadi as ca
import numpy as np

from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.model.examples import double_integrator, planar_rigid_body
from ompl_lqr.model.system import DynamicsFunction, System, finite_difference_jacobians


def test_casadi_function_is_a_system_with_ad_jacobians(rng):
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    th = x[2]
    xdot = ca.vertcat(x[3], x[4], x[5], (ca.cos(th) * u[0] - ca.sin(th) * u[1]) / 7.0,
                      (ca.sin(th) * u[0] + ca.cos(th) * u[1]) / 7.0, u[2] / 0.11)
    sym = DynamicsFunction.from_casadi(ca.Function("planar", [x, u], [xdot]))
    ref = planar_rigid_body()
    assert isinstance(sym, System)
    for _ in range(5):
        xv, uv = rng.normal(size=6), rng.normal(size=3)
        assert np.allclose(sym.f(xv, uv), ref.f(xv, uv), atol=1e-12)
        for a, b in zip(sym.jacobians(xv, uv), ref.jacobians(xv, uv)):
            assert np.allclose(a, b, atol=1e-12)


def test_python_callable_gets_finite_difference_jacobians(rng):
    ref = planar_rigid_body()
    fd = DynamicsFunction(ref.f, 6, 3)
    xv, uv = rng.normal(size=6), rng.normal(size=3)
    for a, b in zip(fd.jacobians(xv, uv), ref.jacobians(xv, uv)):
        assert np.allclose(a, b, atol=1e-7)


def test_example_systems_work_with_discretisation():
    model = DiscreteModel(double_integrator(2), 0.1)
    xs = model.rollout(np.zeros(4), np.ones((10, 2)))
    assert np.allclose(xs[-1][:2], 0.5 * 1.0 ** 2)  # p = a t^2 / 2 at t = 1 s
    A, B = finite_difference_jacobians(planar_rigid_body().f, np.zeros(6), np.zeros(3))
    assert A.shape == (6, 6) and B.shape == (6, 3)
