import numpy as np
import pinocchio as pin
import pytest

from _planning_world import space as di_space
from ompl_lqr.model.discretize import rk4_step
from ompl_lqr.errors import InputError
from ompl_lqr.model import rotations as rot
from ompl_lqr.model.batched import AffineBatch, LockedArmBase, batched_dynamics
from ompl_lqr.planning.space import LQRSpace


def _reduced_reference(model, x, u):
    """Pinocchio ABA on the reduced (arm-locked) free-flyer, mapped to our Euler state."""
    data = model.createData()
    eul, pdot, euldot = x[3:6], x[6:9], x[9:12]
    R, E = rot.rotation(eul), rot.rate_matrix(eul)
    q = np.concatenate([x[:3], pin.Quaternion(R).coeffs()])
    v = np.concatenate([R.T @ pdot, E @ euldot])
    a = pin.aba(model, data, q, v, u)
    er, ep = rot.rate_matrix_derivatives(eul)
    edot = er * euldot[0] + ep * euldot[1]
    out = np.empty(12)
    out[:6] = x[6:]
    out[6:9] = R @ (a[:3] + np.cross(v[3:], v[:3]))
    out[9:] = np.linalg.solve(E, a[3:] - edot @ euldot)
    return out


def test_locked_arm_model_matches_pinocchio_reduced_model(astrobee, rng):
    fm = LockedArmBase(astrobee, joints=[0.3, -0.2])
    X = rng.normal(size=(20, 12))
    X[:, 3:6] = rng.uniform(-1.2, 1.2, (20, 3))
    U = rng.normal(size=(20, 6))
    F = fm.f_batch(X, U)
    ref = np.array([_reduced_reference(fm.reduced_model, X[i], U[i]) for i in range(20)])
    np.testing.assert_allclose(F, ref, atol=1e-10)


def test_locked_arm_at_rest_agrees_with_full_robot(astrobee, rng):
    """With zero velocities the full model's base acceleration under a force with joint torques
    that hold the arm still equals the locked model's (checked via the mass matrix)."""
    fm = LockedArmBase(astrobee, joints=[0.0, 0.0])
    x = astrobee.hover_state([0.1, 0.2, 0.3], [0.1, -0.2, 0.3])
    M = astrobee.mass_matrix(x)
    np.testing.assert_allclose(fm.M, M[:6, :6], atol=1e-10)


def test_affine_systems_are_detected():
    sp = di_space()
    assert isinstance(sp.dynamics, AffineBatch) and sp.is_fast
    X, U = np.random.default_rng(0).normal(size=(5, 4)), np.random.default_rng(1).normal(size=(5, 2))
    ref = np.array([sp.system.f(x, u) for x, u in zip(X, U)])
    np.testing.assert_allclose(sp.dynamics.f_batch(X, U), ref, atol=1e-12)
    assert batched_dynamics(sp.dynamics) is sp.dynamics


def test_cost_to_go_vectorised_matches_loop(rng):
    sp = di_space()
    nodes = sp.sample_uniform(rng, 50)
    target = sp.sample_uniform(rng)
    loc = sp.local(target)
    loop = [0.5 * (n - target) @ loc.S @ (n - target) for n in nodes]
    np.testing.assert_allclose(sp.cost_to_go(nodes, target), loop, rtol=1e-12)
    assert sp.local(target) is loc  # cached per sample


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


@pytest.mark.parametrize("metric", ["attitude_grid", "goal", "sample"])
def test_cached_metric_equals_fresh_dlqr(astrobee, metric):
    from ompl_lqr.model.discretize import series_discretization
    from ompl_lqr.lqr import dlqr

    lo = np.r_[-np.ones(3), -np.pi * np.ones(3), -0.2 * np.ones(6)]
    sp = LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2, steer_steps=5, metric=metric, attitude_bin=0.1)
    goal = np.r_[1.0, 0, 0, 0, 0, 0.4, np.zeros(6)]
    sp.goal_point = goal
    x = np.r_[0.3, 0.2, 0.1, 0.12, -0.27, 0.31, 0.05, 0, 0, 0.01, 0, 0]
    first = sp.local(x)
    again = sp.local(x + np.r_[0.2, 0, 0, 0.01, 0, 0, np.zeros(6)])  # same cell, other state
    op = {"sample": x, "goal": goal, "attitude_grid": np.r_[0, 0, 0, 0.1, -0.3, 0.3, np.zeros(6)]}[metric]
    A, B = sp.dynamics.jacobians(op, np.zeros(6))
    ref = dlqr(*series_discretization(A, B, 0.2), sp.Q, sp.R)
    np.testing.assert_allclose(first.S, ref.S, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(first.K, ref.K, rtol=1e-9, atol=1e-9)
    assert (again.entry == first.entry) == (metric != "sample")
    assert sp.linearizations == (2 if metric == "sample" else 1)


def test_robot_base_and_all_states(astrobee):
    lay = astrobee.layout
    lo, hi = -np.ones(12), np.ones(12)
    base = LQRSpace(astrobee, planned="base", bounds=(lo, hi), dt=0.2, steer_steps=5)
    assert base.nx == 12 and base.nu == 6 and base.is_fast
    st = base.steer(np.zeros(12), 0.1 * np.ones(12))
    assert np.all(np.isfinite(st.states))
    traj = base.to_trajectory(st.states, st.controls)
    assert traj.x.shape[1] == 16 and traj.kind == "planned"
    np.testing.assert_allclose(traj.x[:, lay.base_states], st.states)
    full = LQRSpace(astrobee, planned="all", bounds=(-np.ones(16), np.ones(16)), dt=0.2, steer_steps=2)
    assert full.nx == 16 and full.nu == 8
    assert np.all(np.isfinite(full.steer(np.zeros(16), 0.05 * np.ones(16)).states))


def test_bad_inputs_are_typed():
    with pytest.raises(InputError, match="bounds"):
        di_space(bounds=([0, 0, 0, 0], [0, 1, 1, 1]))
    with pytest.raises(InputError, match="planned"):
        di_space(planned="base")
    with pytest.raises(InputError, match="dt"):
        di_space(dt=-1)
    with pytest.raises(InputError, match="not an LQRSpace setting"):
        di_space().replace(foo=1)


def test_replace_shares_the_ompl_space():
    sp = di_space()
    other = sp.replace(dt=0.05, steer_steps=7)
    assert other.dt == 0.05 and other.steer_steps == 7 and sp.dt == 0.1
    assert other.ompl_space() is sp.ompl_space()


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
