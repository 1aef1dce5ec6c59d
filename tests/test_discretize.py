import numpy as np
import pytest

from ompl_lqr.model.discretize import (DiscreteModel, rk4_jacobians, rk4_step, series_discretization,
                                 zoh_discretization)
from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import double_integrator, planar_rigid_body
from conftest import random_state


def test_rk4_jacobians_match_finite_differences_of_the_step(astrobee, rng):
    h = 0.1
    for _ in range(3):
        x, u = random_state(astrobee, rng, 0.3), rng.normal(size=astrobee.nu) * 0.3
        Ad, Bd = rk4_jacobians(astrobee, x, u, h)
        eps = 1e-6
        step = lambda z, w: rk4_step(astrobee.f, z, w, h)
        Afd = np.column_stack([(step(x + eps * e, u) - step(x - eps * e, u)) / (2 * eps) for e in np.eye(16)])
        Bfd = np.column_stack([(step(x, u + eps * e) - step(x, u - eps * e)) / (2 * eps) for e in np.eye(8)])
        assert np.allclose(Ad, Afd, atol=1e-7)
        assert np.allclose(Bd, Bfd, atol=1e-7)


def test_rk4_on_linear_system_equals_fourth_order_series(rng):
    """On a linear system RK4 is exactly the appendix's truncated series."""
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    from ompl_lqr.model.system import DynamicsFunction
    sys = DynamicsFunction(lambda x, u: A @ x + B @ u, 4, 2, jacobians=lambda x, u: (A, B))
    Ad, Bd = rk4_jacobians(sys, np.zeros(4), np.zeros(2), 0.05)
    As, Bs = series_discretization(A, B, 0.05, order=4)
    assert np.allclose(Ad, As, atol=1e-13) and np.allclose(Bd, Bs, atol=1e-13)


def test_series_converges_to_zoh(rng):
    A = rng.normal(size=(5, 5))
    B = rng.normal(size=(5, 2))
    Az, Bz = zoh_discretization(A, B, 0.1)
    errs = [np.abs(series_discretization(A, B, 0.1, order=k)[0] - Az).max() for k in (1, 2, 4, 8)]
    assert errs == sorted(errs, reverse=True) and errs[-1] < 1e-10


def test_double_integrator_discretisation_is_exact():
    sys = double_integrator(1)
    Ad, Bd = DiscreteModel(sys, 0.2).jacobians(np.zeros(2), np.zeros(1))
    assert np.allclose(Ad, [[1, 0.2], [0, 1]]) and np.allclose(Bd, [[0.02], [0.2]])


def test_linearize_affine_term_is_one_step_defect():
    model = DiscreteModel(planar_rigid_body(), 0.1)
    x = np.array([0.0, 0.0, 0.3, 0.1, 0.0, 0.2])
    u = np.array([0.5, 0.0, 0.01])
    lin = model.linearize(x, u)
    assert np.allclose(lin.g, model.step(x, u) - x)
    # The affine model reproduces a nearby step to second order.
    dx = 1e-4 * np.ones(6)
    assert np.allclose(model.step(x + dx, u), x + lin.A @ dx + lin.g, atol=1e-7)


def test_discrete_model_rejects_bad_step():
    with pytest.raises(InputError, match="h"):
        DiscreteModel(double_integrator(), -0.1)
    with pytest.raises(InputError, match="method"):
        DiscreteModel(double_integrator(), 0.1, method="euler")


def _pendulum_pair():
    """The same nonlinear dynamics as a CasADi Function and as its numpy evaluation."""
    import casadi as ca

    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [ca.vertcat(x[1], -ca.sin(x[0]) - 0.1 * x[1] * x[1] + u[0])])
    return f, lambda z, w: np.asarray(f(z, w), float).ravel()


def test_rk4_step_on_casadi_symbols_equals_the_numpy_step(rng):
    """One arithmetic for numpy and CasADi: the SX step (and an MX one) evaluate to the numpy step."""
    import casadi as ca

    f, f_numpy = _pendulum_pair()
    h = 0.1
    for kind in (ca.SX, ca.MX):
        x, u = kind.sym("x", 2), kind.sym("u", 1)
        step = ca.Function("F", [x, u], [rk4_step(f, x, u, h)])
        for _ in range(5):
            x0, u0 = rng.normal(size=2), rng.normal(size=1)
            np.testing.assert_allclose(np.asarray(step(x0, u0), float).ravel(), rk4_step(f_numpy, x0, u0, h),
                                       rtol=0, atol=1e-12)


def test_rk4_step_on_a_batch_equals_row_by_row(astrobee, rng):
    """A row-wise f_batch on (m, n) rows: the batched step is the single-state step of every row."""
    from ompl_lqr.model.batched import LockedArmBase

    base = LockedArmBase(astrobee)
    X = rng.normal(size=(7, 12)) * 0.3
    U = rng.normal(size=(7, 6)) * 0.3
    batch = rk4_step(base.f_batch, X, U, 0.1)
    rows = np.array([rk4_step(base.f, x, u, 0.1) for x, u in zip(X, U)])
    np.testing.assert_allclose(batch, rows, rtol=0, atol=1e-12)
