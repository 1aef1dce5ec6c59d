"""OMPL's control planners on the planning problem (planning/kinodynamic.py): the set-up shares the
problem's space, checker and goal; a small problem solves exactly; the propagated path is an RK4
rollout of its controls (robot base model, double integrator); controls stay inside the limits."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.planning import registry
from ompl_lqr.planning.kinodynamic import KinodynamicProblem
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene

from _planning_world import checker, space

SMALL = {"name": "kino_small", "robot": "astrobee_arm",
         "bounds": {"position": {"low": [-0.5, -0.5, -0.5], "high": [1.0, 0.5, 0.5]}},
         "start": {"position": [0, 0, 0]}, "goal": {"position": [0.3, 0, 0], "tolerance": 0.28}, "obstacles": {}}


@pytest.fixture(scope="module")
def kino():
    return KinodynamicProblem(PlanningProblem.from_scene(Scene.from_dict(SMALL), dt=0.2), max_steps=5)


def reference_rollout(f, x0, controls, h):
    """Classical RK4 written out step by step on the single-state model (the test's own loop)."""
    xs = [np.asarray(x0, float)]
    for u in controls:
        x = xs[-1]
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        xs.append(x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(xs)


def test_setup_shares_the_problem(kino):
    pr, sp = kino.problem, kino.space
    assert kino.si.getPropagationStepSize() == pytest.approx(0.2)
    assert (kino.si.getMinControlDuration(), kino.si.getMaxControlDuration()) == (1, 5)
    b = kino.control_space.getBounds()
    np.testing.assert_array_equal([b.low[i] for i in range(sp.nu)], sp.u_low)
    np.testing.assert_array_equal([b.high[i] for i in range(sp.nu)], sp.u_high)
    np.testing.assert_array_equal(sp.u_high, pr.space.system.limits.upper[sp.inputs])   # the actuator limits
    assert kino.goal_region.getThreshold() == pr.goal_region.getThreshold()
    np.testing.assert_array_equal(kino.goal_region.target, pr.goal)
    # the validity checker: the geometric one, plus the state bounds
    st = sp.new_state(kino.si, pr.start)
    assert kino.si.isValid(st)
    x = pr.start.copy()
    x[9] = 1.0                                   # a roll rate beyond the 10 deg/s bound
    sp.set_state(st, x)
    assert not kino.si.isValid(st)
    x = pr.start.copy()
    x[0] = 5.0                                   # outside the workspace
    sp.set_state(st, x)
    assert not kino.si.isValid(st)


def test_propagator_is_one_rk4_step_of_the_base_model(kino):
    sp = kino.space
    rng = np.random.default_rng(3)
    x = kino.start + rng.normal(0, 0.05, sp.nx)
    u = rng.uniform(sp.u_low, sp.u_high)
    s, out = sp.new_state(kino.si, x), kino.si.allocState()
    c = kino.si.allocControl()
    for i in range(sp.nu):
        c[i] = float(u[i])
    kino.propagate(s, c, 0.2, out)
    np.testing.assert_allclose(sp.to_numpy(out), reference_rollout(sp.dynamics.f, x, [u], 0.2)[-1], rtol=0, atol=1e-12)


def test_small_problem_solves_exactly_and_the_path_is_the_rk4_rollout_of_its_controls():
    """The 2-D double integrator around a ball (tests/_planning_world.py): control RRT solves it in
    well under a second (the robot's 12-D goal region is too small for random controls to hit
    reliably in a unit test: docs/benchmarks.md)."""
    sp = space(u_limits=([-1, -1], [1, 1]))
    kino = KinodynamicProblem(PlanningProblem(sp, checker(), [0, 0, 0, 0], [2, 2, 0, 0], goal_tolerance=0.3),
                              dt=0.1, max_steps=10)
    result = kino.solve("oc_rrt", time=20.0)      # stops at the first exact solution
    assert result.exact, result.status
    X, U = result.states, result.controls
    assert X.shape == (len(U) + 1, sp.nx) and len(U) >= 1
    np.testing.assert_array_equal(X[0], kino.start)
    assert kino.goal_region.distances(X[-1])[0][0]                 # ends inside the goal region
    assert np.all(U >= sp.u_low) and np.all(U <= sp.u_high)         # controls inside the limits
    np.testing.assert_allclose(X, reference_rollout(sp.dynamics.f, X[0], U, 0.1), rtol=0, atol=1e-9)
    assert kino.problem.checker.states_free(X).all() and sp.in_bounds(X).all()
    assert kino.problem.checker.trajectories_free(X)                # around the ball, not through it
    traj = result.trajectory
    np.testing.assert_allclose(np.diff(traj.t), 0.1)
    np.testing.assert_allclose(sp.project(traj.x), X, atol=1e-12)
    np.testing.assert_allclose(traj.u[:-1, sp.inputs], U)
    assert np.isfinite(result.cost) and result.progress["propagations"] > 0


@pytest.mark.parametrize("name", ["oc_rrt", "oc_est", "oc_kpiece1"])
def test_control_planners_on_the_robot_give_rk4_rollouts(kino, name):
    result = kino.solve(name, time=0.3)
    assert result.planner == name and result.status in ("Exact solution", "Approximate solution")
    if result.states is not None:
        np.testing.assert_allclose(result.states,
                                   reference_rollout(kino.space.dynamics.f, result.states[0], result.controls, 0.2),
                                   rtol=0, atol=1e-9)


def test_control_planner_needs_a_control_problem(kino):
    with pytest.raises(InputError, match="control space"):
        registry.make_planner("oc_rrt", kino.problem.si, kino.space)
    with pytest.raises(InputError, match="not a control planner"):
        kino.make_planner("rrtstar")
    with pytest.raises(InputError, match="min_steps"):
        KinodynamicProblem(kino.problem, min_steps=3, max_steps=2)
