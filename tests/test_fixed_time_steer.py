"""The fixed-final-state (free final time) LQR steer: its precomputed forms against plain
references (the controllability-Gramian closed form of the minimum-energy problem, a brute-force
KKT solve of the full problem over states and inputs), its targets reached exactly on the linear
model, its limits respected, the tree metric equal to the direct min over horizons, and the
``lqr_rrtstar_kinodynamic`` configuration solving the small planning world."""
import numpy as np
import pytest

from _planning_world import problem, space
from ompl_lqr.errors import OmplLqrError
from ompl_lqr.planning import fixed_time_steer as fts
from ompl_lqr.planning.registry import load_config


def _double_integrator(dt=0.2):
    """The 2-D double integrator discretised exactly (ZOH), states [p; v]."""
    I = np.eye(2)
    A = np.block([[I, dt * I], [np.zeros((2, 2)), I]])
    B = np.vstack([0.5 * dt ** 2 * I, dt * I])
    return A, B


def _kkt_reference(A, B, Q, R, a, b, w, N):
    """min sum_{k<N} 1/2 (y_k - w)'Q(y_k - w) + 1/2 u_k'R u_k s.t. y_{k+1} = A y_k + B u_k, y_0 = a,
    y_N = b, solved as one KKT system over z = [y_0..y_N, u_0..u_{N-1}] (no condensing, no recursion)."""
    d, nu = B.shape
    ny, n = (N + 1) * d, (N + 1) * d + N * nu
    H, g = np.zeros((n, n)), np.zeros(n)
    for k in range(N):
        H[k * d:(k + 1) * d, k * d:(k + 1) * d] = Q
        g[k * d:(k + 1) * d] = -Q @ w
        H[ny + k * nu:ny + (k + 1) * nu, ny + k * nu:ny + (k + 1) * nu] = R
    rows, rhs = [], []
    for k in range(N):
        C = np.zeros((d, n))
        C[:, k * d:(k + 1) * d], C[:, (k + 1) * d:(k + 2) * d] = A, -np.eye(d)
        C[:, ny + k * nu:ny + (k + 1) * nu] = B
        rows.append(C), rhs.append(np.zeros(d))
    for k, v in ((0, a), (N, b)):
        C = np.zeros((d, n))
        C[:, k * d:(k + 1) * d] = np.eye(d)
        rows.append(C), rhs.append(v)
    C, c = np.vstack(rows), np.concatenate(rhs)
    K = np.block([[H, C.T], [C, np.zeros((len(c), len(c)))]])
    z = np.linalg.lstsq(K, np.concatenate([-g, c]), rcond=None)[0][:n]
    Y, U = z[:ny].reshape(N + 1, d), z[ny:].reshape(N, nu)
    cost = sum(0.5 * (Y[k] - w) @ Q @ (Y[k] - w) + 0.5 * U[k] @ R @ U[k] for k in range(N))
    return Y, U, cost


def test_forms_match_the_controllability_gramian_closed_form():
    """Q = 0 (minimum energy): cost 1/2 e' W_N^-1 e, e = b - A^N a, W_N = sum A^k B R^-1 B' A'^k, and
    u_k = R^-1 B' A'^(N-1-k) W_N^-1 e, for every horizon of the ladder."""
    A, B = _double_integrator()
    R = np.diag([0.5, 2.0])
    d = A.shape[0]
    forms = fts.HorizonForms.build(A, B, np.zeros((d, d)), R, np.zeros(d), fts.ladder(40))
    rng = np.random.default_rng(0)
    for h, N in enumerate(forms.N):
        a, b = rng.normal(size=d), rng.normal(size=d)
        s = np.concatenate([a, b, rng.normal(size=d)])       # w: irrelevant without a state cost
        Ri = np.linalg.inv(R)
        W = sum(np.linalg.matrix_power(A, k) @ B @ Ri @ B.T @ np.linalg.matrix_power(A, k).T for k in range(N))
        e = b - np.linalg.matrix_power(A, N) @ a
        lam = np.linalg.solve(W, e)
        U_ref = np.array([Ri @ B.T @ np.linalg.matrix_power(A, N - 1 - k).T @ lam for k in range(N)])
        Y, U = forms.path(h, s)
        np.testing.assert_allclose(U, U_ref, rtol=1e-9, atol=1e-9 * np.abs(U_ref).max())
        np.testing.assert_allclose(Y[-1], b, atol=1e-9)
        ref_cost = 0.5 * e @ lam
        assert abs(0.5 * s @ forms.P[h] @ s - ref_cost) <= 1e-9 * max(1.0, ref_cost)


def test_forms_match_a_brute_force_kkt_solve_with_a_state_cost():
    A, B = _double_integrator()
    Q, R = np.diag([1.0, 2.0, 0.5, 0.3]), np.diag([0.5, 1.0])
    d = A.shape[0]
    x_op = np.array([0.3, -0.2, 0.0, 0.0])
    forms = fts.HorizonForms.build(A, B, Q, R, x_op, fts.ladder(30))
    assert forms.N[0] == 2 and forms.N[-1] == 30       # controllability index 2: N = 1 is dropped
    rng = np.random.default_rng(1)
    for h in range(len(forms.N)):
        N = int(forms.N[h])
        s = rng.normal(size=3 * d)
        Y, U = forms.path(h, s)
        Y_ref, U_ref, c_ref = _kkt_reference(A, B, Q, R, s[:d], s[d:2 * d], s[2 * d:], N)
        np.testing.assert_allclose(U, U_ref, atol=1e-9 * max(1.0, np.abs(U_ref).max()))
        np.testing.assert_allclose(Y - x_op, Y_ref, atol=1e-9 * max(1.0, np.abs(Y_ref).max()))
        assert abs(0.5 * s @ forms.P[h] @ s - c_ref) <= 1e-9 * max(1.0, c_ref)
        # the batched cost of the packed forms is the same quadratic form
        assert abs(fts.costs(forms, s[None])[0, h] - c_ref) <= 1e-9 * max(1.0, c_ref)


def test_uncontrollable_model_is_a_clear_error():
    A, B = np.eye(2), np.array([[1.0], [0.0]])
    with pytest.raises(OmplLqrError, match="not controllable"):
        fts.controllability_index(A, B)


def _limited_space(**kw):
    return space(steer_model="fixed_time", connect_steps=60, u_limits=([-0.6, -0.6], [0.6, 0.6]), **kw)


def test_steer_reaches_moving_targets_exactly_on_the_linear_model_within_the_limits():
    sp = _limited_space()
    rng = np.random.default_rng(2)
    X0 = np.column_stack([rng.uniform(0, 1, (20, 2)), rng.uniform(-0.4, 0.4, (20, 2))])
    T = np.column_stack([rng.uniform(0, 1, (20, 2)), rng.uniform(-0.4, 0.4, (20, 2))])
    locs = [sp.local(t) for t in T]
    out = fts.steer_fixed(sp, X0, T, np.array([l.entry for l in locs]))
    assert out.reached.sum() >= 5
    for i in range(len(X0)):
        ent = sp.entry(locs[i].entry)
        # the chosen horizon is the cheapest of the feasible ones (checked horizon by horizon)
        forms, limits = ent.fixed, ent.fixed_limits
        S = fts.augmented(forms, X0[i], T[i], None)
        J = fts.costs(forms, S, forms.count(sp.connect_budget))[0]
        mask = fts.horizon_mask(sp, forms, X0[i], T[i], len(J))[0]
        feas = [h for h in range(len(J)) if mask[h] and limits.feasible(forms, S, h)[0]]
        assert out.reached[i] == bool(feas)
        if not feas:
            assert out.cost[i] == np.inf
            continue
        assert out.cost[i] == pytest.approx(min(J[feas]), rel=1e-12)
        X, U = out.trajectory(i)
        assert len(U) == out.steps[i] <= sp.connect_budget
        y = X0[i] - ent.x_op                          # replay the inputs on the discrete linear model
        for k, u in enumerate(U):
            y = ent.A @ y + ent.B @ u
            np.testing.assert_allclose(y + ent.x_op, X[k + 1], atol=1e-9)
        np.testing.assert_allclose(y + ent.x_op, T[i], atol=1e-9)
        assert (U >= sp.u_low - 1e-9).all() and (U <= sp.u_high + 1e-9).all()
        assert (X[:, 2:] >= sp.low[2:] - 1e-9).all() and (X[:, 2:] <= sp.high[2:] + 1e-9).all()


def test_tree_metric_is_the_direct_min_over_horizons():
    pr = problem(steer_model="fixed_time", connect_steps=60, u_limits=([-0.6, -0.6], [0.6, 0.6]))
    p = pr.make_planner("lqr_rrtstar_kinodynamic", seed=3)
    pr.ss.setPlanner(p)
    pr.ss.solve(0.01)
    while p.n < 40 and p.iterations < 2000:
        p.iterate()
    sp = p.space
    x = sp.sample_uniform(np.random.default_rng(4))
    loc = sp.local(x)
    got = p.metric_to_all(x, loc)
    ent = sp.entry(loc.entry)
    for i in range(p.n):
        S = fts.augmented(ent.fixed, p.X[i], x, p._about)
        J = np.array([0.5 * S[0] @ P @ S[0] for P in ent.fixed.P])
        mask = fts.horizon_mask(sp, ent.fixed, p.X[i], x)[0]
        ref = J[mask].min() if mask.any() else J[-1]
        assert got[i] == pytest.approx(ref, rel=1e-9, abs=1e-12)


def test_kinodynamic_config_declares_its_settings_and_solves_the_small_world():
    cfg = load_config("lqr_rrtstar_kinodynamic")
    assert cfg.space["steer_model"] == "fixed_time" and cfg.params["sample_rates"] is True
    pr = problem()
    assert pr.make_planner("lqr_rrtstar_kinodynamic").space.steer_model == "fixed_time"
    res = pr.solve("lqr_rrtstar_kinodynamic", iterations=200, time=120.0, seed=1)   # the same run on any load
    assert res.exact
    assert pr.checker.trajectories_free(res.states[None])[0]
    np.testing.assert_allclose(res.states[0], pr.start)
    assert np.linalg.norm(res.states[-1] - pr.goal) <= 0.05
