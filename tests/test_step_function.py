"""The nonlinear MPC's prediction model (control/step_function.py): CasADi RK4 against numpy's,
compiled derivatives, the payload step."""
import casadi as ca
import numpy as np
import pytest

from ompl_lqr.control.ocp import OcpSpec, single_shooting
from ompl_lqr.control.nmpc_solvers import Ipopt, Panoc, SolverSettings
from ompl_lqr.control.step_function import (PredictionModel, derivative_functions, fix_theta, payload_step,
                                            rk4_function)
from ompl_lqr.errors import InputError
from ompl_lqr.model.discretize import rk4_step
from _nmpc_world import drag_dynamics, massive_dynamics


def test_casadi_rk4_is_the_numpy_rk4(rng):
    """rk4_function on the CasADi dynamics equals model.discretize.rk4_step on the same dynamics
    evaluated numerically (one arithmetic for both), with and without model parameters."""
    F, f = rk4_function(drag_dynamics(), 0.1), drag_dynamics()
    G, g = rk4_function(massive_dynamics(), 0.1), massive_dynamics()
    for _ in range(5):
        x, u = rng.normal(size=6), rng.normal(size=3)
        ref = rk4_step(lambda xk, uk: np.asarray(f(xk, uk)).ravel(), x, u, 0.1)
        np.testing.assert_allclose(np.asarray(F(x, u)).ravel(), ref, rtol=1e-13, atol=1e-13)
        ref = rk4_step(lambda xk, uk: np.asarray(g(xk, uk, 0.7)).ravel(), x, u, 0.1)
        np.testing.assert_allclose(np.asarray(G(x, u, 0.7)).ravel(), ref, rtol=1e-13, atol=1e-13)


@pytest.mark.compiler
def test_compiled_derivatives_match(tmp_path):
    from ompl_lqr.model import codegen

    F = rk4_function(drag_dynamics(), 0.1)
    funs = derivative_functions(F)
    compiled = codegen.compile_functions(funs, name="test_nmpc_step", cache_dir=tmp_path)
    assert codegen.is_compiled(compiled[0])
    x, u = ca.MX.sym("x", 6), ca.MX.sym("u", 3)
    jac = [ca.Function("J", [x, u], [ca.jacobian(G(x, u), ca.vertcat(x, u))]) for G in (F, compiled[0])]
    rng = np.random.default_rng(0)
    xv, uv = rng.normal(size=6), rng.normal(size=3)
    np.testing.assert_allclose(np.asarray(jac[1](xv, uv)), np.asarray(jac[0](xv, uv)), atol=1e-12)


def test_payload_step_matches_the_baked_in_model(astrobee, rng):
    """The robot's (x, u, payload) RK4 step (the PANOC problem's) equals SymbolicModel.with_payload's
    RK4 step, and the single-shooting cost and keep-outs agree for two payloads (no compile)."""
    from ompl_lqr.model.symbolic import SymbolicModel

    F = payload_step(astrobee, 0.1)
    sym = SymbolicModel.from_robot(astrobee)
    N, nx, nu = 3, astrobee.nx, astrobee.nu
    shapes = np.eye(3)[None] / 0.3 ** 2
    kw = dict(Q=np.eye(nx), R=0.1 * np.eye(nu), P_N=2 * np.eye(nx), u_min=-np.ones(nu), u_max=np.ones(nu),
              shapes=shapes)
    shared = single_shooting(OcpSpec(F, N, **kw))
    fun = ca.Function("fg", [shared.nlp["x"], shared.nlp["p"]], [shared.nlp["f"], shared.nlp["g"]])
    x0 = astrobee.hover_state([0.1, 0.2, 0.3], [0.1, -0.1, 0.2], [0.3, 0.4])
    U = rng.normal(scale=0.3, size=N * nu)
    Xr, Ur, C = rng.normal(size=(N + 1, nx)), rng.normal(size=(N, nu)), rng.normal(size=(N, 1, 3))
    for mass in (0.0, 1.0):
        step = sym.with_payload(mass).rk4(0.1)
        np.testing.assert_allclose(np.asarray(F(x0, U[:nu], mass)).ravel(), np.asarray(step(x0, U[:nu])).ravel(),
                                   atol=1e-12)
        np.testing.assert_allclose(np.asarray(fix_theta(F, mass)(x0, U[:nu])).ravel(),
                                   np.asarray(step(x0, U[:nu])).ravel(), atol=1e-12)
        bake = single_shooting(OcpSpec(step, N, **kw))
        ref = ca.Function("fg", [bake.nlp["x"], bake.nlp["p"]], [bake.nlp["f"], bake.nlp["g"]])
        got = fun(U, shared.spec.parameter(x0, Xr, Ur, C, theta=[mass]))
        want = ref(U, bake.spec.parameter(x0, Xr, Ur, C))
        for a, b in zip(got, want):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-10)
    with pytest.raises(InputError, match="theta"):
        shared.spec.parameter(x0, Xr, Ur, C)                          # the payload is not optional


def test_prediction_model_payload_and_jacobians(rng):
    """With a (x, u, payload) Function the PANOC back-end keeps the payload an input (the NLP's
    step) and F follows set_payload; the Jacobians are F's; other back-ends refuse such a Function."""
    model = PredictionModel.build(None, 0.1, Panoc(SolverSettings()), "ss", dynamics=massive_dynamics(),
                                  compiled=False)
    assert model.payload_is_parameter and model.nlp_step.n_in() == 3 and model.compiled
    x, u = rng.normal(size=6), rng.normal(size=3)
    model.set_payload(2.0)
    want = np.asarray(model.nlp_step(x, u, 2.0)).ravel()
    np.testing.assert_allclose(np.asarray(model.F(x, u)).ravel(), want, atol=1e-14)
    A, B = (np.asarray(m) for m in model.jacobians(x, u))
    h = 1e-6
    fd = (np.asarray(model.F(x + h * np.eye(6)[0], u)).ravel() - np.asarray(model.F(x - h * np.eye(6)[0], u)).ravel()) / (2 * h)
    np.testing.assert_allclose(A[:, 0], fd, atol=1e-7)
    assert B.shape == (6, 3)
    with pytest.raises(InputError, match="payload"):
        model.set_payload(-1.0)
    with pytest.raises(InputError, match="PANOC"):
        PredictionModel.build(None, 0.1, Ipopt(SolverSettings()), "ss", dynamics=massive_dynamics(), compiled=False)
    plain = PredictionModel.build(None, 0.1, Ipopt(SolverSettings()), "ss", dynamics=drag_dynamics(), compiled=False)
    assert not plain.payload_is_parameter and not plain.compiled
    with pytest.raises(InputError, match="payload"):
        plain.set_payload(1.0)


def _so3_robot(turn=(0.3, 1.0, -0.5)):
    from ompl_lqr.model import RobotModel, so3

    robot = RobotModel.load("astrobee_arm", attitude="so3")
    robot.set_chart_centre(so3.exp3(np.array(turn)))
    return robot


def test_so3_chart_centre_is_a_parameter_of_the_step(rng):
    """An so3 robot's (x, u, theta) step takes the chart centre in theta = [payload, vec(C)]: at a
    chart it equals the step with that chart built in (1e-12), and the PANOC prediction model
    follows a re-centred robot (PredictionModel.follow_chart) to the freshly built step."""
    from ompl_lqr.control.step_function import model_parameters, step_function
    from ompl_lqr.model import so3

    robot = _so3_robot()
    F = payload_step(robot, 0.1)
    assert F.size1_in(2) == 10
    model = PredictionModel.build(robot, 0.1, Panoc(SolverSettings(tol=1e-3)), "ss", compiled=False)
    assert model.chart_is_parameter and np.allclose(model.theta[1:], robot.chart_centre.ravel(order="F"))
    for turn in ((0.3, 1.0, -0.5), (0.0, np.pi / 2, 0.0), (-2.0, 0.4, 1.1)):
        robot.set_chart_centre(so3.exp3(np.array(turn)))
        robot.set_payload(0.7)
        baked, _ = step_function(robot, 0.1, compiled=False)
        model.set_payload(0.7)
        model.follow_chart(robot)
        for _ in range(3):
            x, u = 0.5 * rng.normal(size=robot.nx), rng.normal(size=robot.nu)
            ref = np.asarray(baked(x, u)).ravel()
            np.testing.assert_allclose(np.asarray(F(x, u, model_parameters(robot))).ravel(), ref, atol=1e-12)
            np.testing.assert_allclose(np.asarray(model.F(x, u)).ravel(), ref, atol=1e-12)
    robot.set_payload(0.0)


def test_a_built_in_chart_refuses_a_moved_robot():
    """A back-end that bakes the model (IPOPT) has the chart built in: once the robot's chart centre
    moves, follow_chart raises ModelError instead of predicting in a stale chart."""
    from ompl_lqr.errors import ModelError
    from ompl_lqr.model import so3

    robot = _so3_robot()
    model = PredictionModel.build(robot, 0.1, Ipopt(SolverSettings(tol=1e-3)), "ss", compiled=False)
    assert not model.chart_is_parameter and model.theta.shape == (1,)
    model.follow_chart(robot)                      # the chart it was built in: fine
    robot.set_chart_centre(so3.exp3(np.array([0.0, 0.2, 0.0])))
    with pytest.raises(ModelError, match="chart centre moved"):
        model.follow_chart(robot)
    with pytest.raises(InputError, match="chart_centre"):
        model.set_chart_centre(np.eye(3))
