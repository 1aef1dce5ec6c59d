"""LQRObjective against costs computed from first principles (tests/_lqr_reference.py): scipy's DARE
on finite-difference Jacobians for a nonlinear model, and the brute-force optimal control cost of
steering a double integrator to a rest target (no Riccati equation at all)."""
import numpy as np
import pytest
from ompl import base as ob

from _lqr_reference import dare, double_integrator_step, fd_jacobians, optimal_cost, zoh
from _planning_world import problem
from ompl_lqr.model.examples import planar_rigid_body
from ompl_lqr.planning.objective import LQRObjective, path_cost
from ompl_lqr.planning.space import LQRSpace


def test_motion_cost_is_the_dare_cost_to_go_about_the_target(rng):
    """Nonlinear planar body, metric "sample" (the LQR is linearised at the target b itself):
    motionCost(a, b) = 1/2 (a - b)' S_b (a - b), S_b from scipy's DARE on the finite-difference
    Jacobians of f at (b, u = 0), discretised by the exact ZOH. The body-frame forces and anisotropic
    weights make S_b depend on b's heading, so a swapped argument or the S of another state fails."""
    model = planar_rigid_body()
    Q, R, dt = np.diag([1.0, 3.0, 0.5, 0.2, 0.6, 0.1]), np.diag([0.5, 1.5, 2.0]), 0.1   # anisotropic
    space = LQRSpace(model, planned="all", bounds=([-2, -2, -np.pi, -1, -1, -1], [2, 2, np.pi, 1, 1, 1]),
                     Q=Q, R=R, dt=dt, metric="sample")
    si = ob.SpaceInformation(space.ompl_space())
    obj = LQRObjective(si, space)

    def f_batch(X, U):
        return np.array([model.f(x, u) for x, u in zip(X, U)])

    asym = 0.0
    for _ in range(8):
        a, b = space.sample_uniform(rng), space.sample_uniform(rng)
        S_b, _ = dare(*zoh(*fd_jacobians(f_batch, b, np.zeros(3)), dt), Q, R)
        ref = 0.5 * (a - b) @ S_b @ (a - b)
        sa, sb = space.new_state(si, a), space.new_state(si, b)
        got = obj.motionCost(sa, sb).value()
        assert got == pytest.approx(ref, rel=1e-6)
        asym = max(asym, abs(got - obj.motionCost(sb, sa).value()) / ref)
        assert obj.motionCostHeuristic(sa, sb).value() == 0.0
        assert obj.stateCost(sa).value() == 0.0
    assert asym > 1e-3          # the check above can tell V_b(a) from V_a(b)


def test_motion_cost_is_the_optimal_cost_of_steering_to_a_rest_target(rng):
    """The test world (2-D double integrator): for a target at rest, motionCost(a, b) is the least
    cost sum_k 1/2 (e'Qe + u'Ru) of any input sequence that takes a to b on x+ = A x + B u (A, B
    written out), found by one least-squares solve over a long horizon, not by a Riccati equation."""
    pr = problem()
    obj = LQRObjective(pr.si, pr.space)
    A, B = double_integrator_step(2, pr.space.dt)
    a, b = pr.space.sample_uniform(rng, 6), pr.space.sample_uniform(rng, 6)
    b[:, 2:] = 0.0                                    # rest targets: the error dynamics are linear
    ref, xs, _ = optimal_cost(A, B, pr.space.Q, pr.space.R, a - b, N=200)
    assert np.all(np.linalg.norm(xs[:, -1], axis=1) < 1e-5 * np.linalg.norm(a - b, axis=1))   # long enough
    for ai, bi, best in zip(a, b, ref):
        got = obj.motionCost(pr.space.new_state(pr.si, ai), pr.space.new_state(pr.si, bi)).value()
        assert got == pytest.approx(best, rel=1e-7)


def test_stock_rrtstar_optimises_the_lqr_objective():
    pr = problem()
    res = pr.solve("rrtstar_lqr", time=1.0)
    assert res.exact
    # the reported cost is the edge-by-edge DARE cost-to-go (one S: the model is linear)
    S, _ = dare(*double_integrator_step(2, pr.space.dt), pr.space.Q, pr.space.R)
    d = res.states[:-1] - res.states[1:]
    assert res.cost == pytest.approx(0.5 * np.einsum("ki,ij,kj->", d, S, d), rel=1e-7)
    assert res.cost == pytest.approx(path_cost(pr.space, res.states))
    assert np.isfinite(res.cost) and res.cost > 0
