"""LQR steering (planning/steering.py): linear and nonlinear closed loops against step-by-step
references, input limits, divergence, nonlinear flights."""
import numpy as np
import pytest

from _planning_world import space as di_space
from ompl_lqr.model.discretize import rk4_step
from ompl_lqr.planning import steering
from ompl_lqr.planning.space import LQRSpace


def test_steer_reaches_target_and_matches_step_by_step_reference():
    sp = di_space(steer_steps=200, steer_model="nonlinear")
    x0, x1 = np.array([0.0, 0.0, 0.0, 0.0]), np.array([1.0, -0.5, 0.0, 0.0])
    st = sp.steer(x0, x1)
    assert st.reached
    np.testing.assert_allclose(st.states[-1], x1)
    loc = sp.local(x1)
    x, cost = x0.copy(), 0.0
    for k in range(len(st.controls)):
        u = loc.K @ (x - x1)
        cost += 0.5 * ((x - x1) @ sp.Q @ (x - x1) + u @ sp.R @ u)
        np.testing.assert_allclose(st.controls[k], u, atol=1e-12)
        x = rk4_step(sp.system.f, x, u, sp.dt)
        if k < len(st.controls) - 1:
            np.testing.assert_allclose(st.states[k + 1], x, atol=1e-12)
    assert st.cost == pytest.approx(cost)
    # for a linear system the closed-loop cost is the metric (up to the reach tolerance)
    assert st.cost == pytest.approx(sp.distance(x0, x1), rel=2e-2)


def test_steer_batch_equals_single_steers(rng):
    sp = di_space(steer_steps=40, steer_model="nonlinear")
    X0, T = sp.sample_uniform(rng, 4), sp.sample_uniform(rng, 4)
    locs = [sp.local(t) for t in T]
    out = sp.steer_batch(X0, T, np.array([l.K for l in locs]), np.array([l.S for l in locs]))
    for i in range(4):
        one = sp.steer(X0[i], T[i])
        xs, us = out.trajectory(i)
        np.testing.assert_allclose(xs, one.states, atol=1e-12)
        assert out.cost[i] == pytest.approx(one.cost)


def test_truncated_steer_respects_budget():
    sp = di_space(steer_steps=5)
    st = sp.steer([0, 0, 0, 0], [2, 2, 0, 0])
    assert not st.reached and st.states.shape == (6, 4) and st.controls.shape == (5, 2)


def test_input_limits_clip_controls():
    sp = di_space(steer_steps=20, u_limits=([-0.1, -0.1], [0.1, 0.1]), steer_model="nonlinear")
    st = sp.steer([0, 0, 0, 0], [2, 2, 0, 0])
    assert np.abs(st.controls).max() <= 0.1 + 1e-12


def test_linear_steer_flags_input_limits():
    sp = di_space(steer_steps=20, u_limits=([-0.1, -0.1], [0.1, 0.1]))
    far, near = np.array([2.0, 2, 0, 0]), np.array([0.01, 0.01, 0, 0])
    out = sp.steer_many(np.zeros((2, 4)), np.stack([far, near]), [sp.local(far), sp.local(near)])
    assert not out.within_limits[0] and out.within_limits[1]
    assert np.abs(out.controls[0]).max() > 0.1 and np.abs(out.controls[1]).max() <= 0.1


def _linear_loop(sp, x0, target, steps):
    """Plain step-by-step reference of the linear closed loop about ``target``."""
    loc = sp.local(target)
    ent = sp.entry(loc.entry)
    x_op = ent.x_op
    x, xs, us, cost = np.array(x0, float), [np.array(x0, float)], [], 0.0
    for _ in range(steps):
        u = ent.K @ (x - target)
        cost += 0.5 * ((x - target) @ sp.Q @ (x - target) + u @ sp.R @ u)
        x = x_op + ent.A @ (x - x_op) + ent.B @ u
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us), cost


@pytest.mark.parametrize("moving", [False, True])
def test_batched_linear_steer_equals_step_by_step_loop(astrobee, rng, moving):
    lo = np.r_[-np.ones(3), -0.5 * np.ones(3), -0.2 * np.ones(6)]
    sp = LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2, steer_steps=10, reach_tolerance=1e-6)
    X0 = sp.sample_uniform(rng, 5)
    T = 0.3 * sp.sample_uniform(rng, 5)
    if not moving:
        T[:, 6:] = 0.0
    locs = [sp.local(t) for t in T]
    out = sp.steer_many(X0, T, locs, 10)
    assert len({l.entry for l in locs}) > 1  # several attitude cells in one batch
    for i in range(5):
        xs, us, cost = _linear_loop(sp, X0[i], T[i], int(out.steps[i]))
        got_x, got_u = out.trajectory(i)
        if out.reached[i]:
            xs[-1] = T[i]
        np.testing.assert_allclose(got_x, xs, atol=1e-10)
        np.testing.assert_allclose(got_u, us, atol=1e-10)
        assert out.cost[i] == pytest.approx(cost, rel=1e-10)
    # one shared target: the single-entry einsum path gives the same as the per-row path
    same = sp.steer_many(X0, np.repeat(T[:1], 5, 0), locs[0], 10)
    for i in range(5):
        xs, us, cost = _linear_loop(sp, X0[i], T[0], int(same.steps[i]))
        np.testing.assert_allclose(same.trajectory(i)[1], us, atol=1e-10)


def test_rest_target_linear_cost_is_the_metric():
    sp = di_space(steer_steps=30, connect_steps=400, reach_tolerance=1e-8)
    x0, x1 = np.array([0.0, 0.0, 0.1, 0.0]), np.array([1.0, -0.5, 0.0, 0.0])
    st = sp.steer(x0, x1, 400)
    assert st.reached
    assert st.cost == pytest.approx(sp.distance(x0, x1), rel=1e-6)


def test_diverging_steer_is_rejected_without_overflow_warnings():
    """A destabilising gain (-K) blows the closed loop up; the rollout is stopped explicitly before
    any step overflows (no RuntimeWarning), the healthy row of the same batch is unaffected."""
    import warnings
    sp = di_space(steer_steps=400, steer_model="nonlinear", u_limits=None)
    T = np.array([[2.0, 2.0, 0, 0], [1.0, 0.5, 0, 0]])
    X0 = np.zeros((2, 4))
    loc = [sp.local(t) for t in T]
    K = np.array([-20 * loc[0].K, loc[1].K])
    S = np.array([l.S for l in loc])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out = sp.steer_batch(X0, T, K, S)
    assert not out.reached[0] and out.steps[0] < 400
    assert np.all(np.isfinite(out.states)) and np.all(np.abs(out.states[0]) <= sp.divergence_limit * 1.1 + 1e3)
    assert sp.diverging(out.states[0, out.steps[0]][None])[0]
    ref = sp.steer_batch(X0[1:], T[1:], K[1:], S[1:])
    np.testing.assert_allclose(out.states[1], ref.states[0])
    assert out.reached[1]


def test_batched_rk4_equals_rk4_step_row_by_row(astrobee, rng):
    lo = np.r_[-np.ones(3), -0.5 * np.ones(3), -0.2 * np.ones(6)]
    sp = LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2)
    X, U = sp.sample_uniform(rng, 6), rng.normal(size=(6, 6))
    got = steering.rk4(sp, X, U)
    for i in range(6):
        np.testing.assert_array_equal(got[i], rk4_step(sp.dynamics.f_batch, X[i:i + 1], U[i:i + 1], 0.2)[0])
        np.testing.assert_allclose(got[i], rk4_step(sp.dynamics.f, X[i], U[i], 0.2), rtol=1e-12, atol=1e-12)


def test_track_nonlinear_equals_a_plain_loop():
    sp = di_space(u_limits=([-0.3, -0.3], [0.3, 0.3]))
    targets, steps = np.array([[0.5, 0.2, 0, 0], [1.0, 1.0, 0, 0]]), [7, 12]
    xs, us = sp.track_nonlinear(np.zeros(4), targets, steps)
    x, ref_x, ref_u = np.zeros(4), [np.zeros(4)], []
    for t, n in zip(targets, steps):
        K = sp.local(t).K
        for _ in range(n):
            u = np.clip(K @ (x - t), -0.3, 0.3)
            x = rk4_step(sp.system.f, x, u, sp.dt)
            ref_x.append(x)
            ref_u.append(u)
    np.testing.assert_allclose(xs, ref_x, atol=1e-12)
    np.testing.assert_allclose(us, ref_u, atol=1e-12)
    assert np.abs(us).max() > 0.29                   # the limits were active


def test_limit_scale_is_the_largest_feasible_factor(rng):
    low, high = -np.array([1.0, 2.0]), np.array([0.5, 3.0])
    for _ in range(20):
        U = rng.normal(scale=2.0, size=(5, 2))
        alpha = steering.limit_scale(U, low, high)
        assert 0 < alpha <= 1 and np.all((alpha * U >= low) & (alpha * U <= high))
        if alpha < 1:                                 # just inside: 0.1 % more leaves the box
            assert not np.all((alpha / 0.998 * U >= low) & (alpha / 0.998 * U <= high))
