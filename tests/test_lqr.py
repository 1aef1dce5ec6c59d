import numpy as np
import pytest
import scipy.linalg as sl

from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.errors import NotPositiveDefiniteError, ShapeError, UncontrollableError
from ompl_lqr.lqr import QuadraticCost, dlqr, simulate_closed_loop, solve_ltv_lqr


def random_problem(rng, N=6, nx=4, nu=2):
    A = np.eye(nx) + 0.1 * rng.normal(size=(N, nx, nx))
    B = rng.normal(size=(N, nx, nu))
    g = 0.1 * rng.normal(size=(N, nx))
    L = rng.normal(size=(N, nx + nu, nx + nu))
    W = L @ np.transpose(L, (0, 2, 1)) + 0.1 * np.eye(nx + nu)
    cost = QuadraticCost.create(N, Q=W[:, :nx, :nx], R=W[:, nx:, nx:], P=W[:, nx:, :nx],
                                q=rng.normal(size=(N, nx)), r=rng.normal(size=(N, nu)),
                                QN=np.eye(nx) * 2.0, qN=rng.normal(size=nx))
    return A, B, g, cost


def kkt_solve(A, B, g, cost, dx0):
    """Brute force: the whole finite-horizon problem as one equality-constrained QP (KKT system)."""
    N, nx, nu = B.shape
    nz = (N + 1) * nx + N * nu
    H = np.zeros((nz, nz))
    h = np.zeros(nz)
    xi = lambda k: slice(k * nx, (k + 1) * nx)
    ui = lambda k: slice((N + 1) * nx + k * nu, (N + 1) * nx + (k + 1) * nu)
    for k in range(N):
        H[xi(k), xi(k)] += cost.Q[k]
        H[ui(k), ui(k)] += cost.R[k]
        H[ui(k), xi(k)] += cost.P[k]
        H[xi(k), ui(k)] += cost.P[k].T
        h[xi(k)] += cost.q[k]
        h[ui(k)] += cost.r[k]
    H[xi(N), xi(N)] += cost.QN
    h[xi(N)] += cost.qN
    rows = []
    rhs = []
    E0 = np.zeros((nx, nz)); E0[:, xi(0)] = np.eye(nx); rows.append(E0); rhs.append(dx0)
    for k in range(N):
        E = np.zeros((nx, nz))
        E[:, xi(k + 1)] = np.eye(nx); E[:, xi(k)] = -A[k]; E[:, ui(k)] = -B[k]
        rows.append(E); rhs.append(g[k])
    C = np.vstack(rows)
    d = np.concatenate(rhs)
    KKT = np.block([[H, C.T], [C, np.zeros((C.shape[0], C.shape[0]))]])
    sol = np.linalg.solve(KKT, np.concatenate([-h, d]))
    z = sol[:nz]
    J = 0.5 * z @ H @ z + h @ z
    xs = np.array([z[xi(k)] for k in range(N + 1)])
    us = np.array([z[ui(k)] for k in range(N)])
    return J, xs, us


def test_riccati_matches_brute_force_kkt(rng):
    for _ in range(5):
        A, B, g, cost = random_problem(rng)
        sol = solve_ltv_lqr(A, B, cost, g)
        dx0 = rng.normal(size=4)
        J, xs, us = kkt_solve(A, B, g, cost, dx0)
        assert sol.value(dx0) == pytest.approx(J, abs=1e-9)
        dxs, dus = simulate_closed_loop(sol, A, B, g, dx0)
        assert np.allclose(dus, us, atol=1e-9) and np.allclose(dxs, xs, atol=1e-9)


def test_cost_to_go_equals_closed_loop_cost_at_every_step(rng):
    A, B, g, cost = random_problem(rng, N=10)
    sol = solve_ltv_lqr(A, B, cost, g)
    dxs, dus = simulate_closed_loop(sol, A, B, g, rng.normal(size=4))
    for k in range(sol.N + 1):
        tail = sum(cost.stage(j, dxs[j], dus[j]) for j in range(k, sol.N)) + cost.terminal(dxs[-1])
        assert sol.value(dxs[k], k) == pytest.approx(tail, abs=1e-9)


def test_infinite_horizon_matches_scipy_dare(rng, astrobee):
    d = DiscreteModel(astrobee, 0.1)
    A, B = d.jacobians(astrobee.hover_state(), np.zeros(8))
    Q, R = np.diag(rng.uniform(0.5, 5, 16)), np.diag(rng.uniform(0.1, 1, 8))
    P = 0.01 * rng.normal(size=(8, 16))
    lqr = dlqr(A, B, Q, R, P)
    S = sl.solve_discrete_are(A, B, Q, R, s=P.T)
    K = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A + P)
    assert np.allclose(lqr.S, S, rtol=1e-9, atol=1e-9)
    assert np.allclose(lqr.K, K, rtol=1e-9, atol=1e-9)
    assert np.all(np.abs(np.linalg.eigvals(A + B @ lqr.K)) < 1.0)


def test_long_horizon_ltv_converges_to_dare(rng):
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    N = 400
    cost = QuadraticCost.create(N, Q=np.eye(2), R=np.eye(1))
    sol = solve_ltv_lqr(np.repeat(A[None], N, 0), np.repeat(B[None], N, 0), cost)
    assert np.allclose(sol.S[0], dlqr(A, B, np.eye(2), np.eye(1)).S, atol=1e-9)


def test_uncontrollable_pair_is_reported():
    A = np.eye(2)
    B = np.array([[1.0], [0.0]])
    with pytest.raises(UncontrollableError, match="eigenvalue 1"):
        dlqr(A, B, np.eye(2), np.eye(1))


def test_bad_weights_and_shapes_are_reported():
    with pytest.raises(NotPositiveDefiniteError, match=r"R\[0\]"):
        QuadraticCost.create(3, Q=np.eye(2), R=-np.eye(1))
    with pytest.raises(NotPositiveDefiniteError, match="R"):
        dlqr(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(ShapeError, match="B"):
        dlqr(np.eye(2), np.eye(3), np.eye(2), np.eye(3))
    with pytest.raises(ValueError, match="NaN"):
        dlqr(np.full((2, 2), np.nan), np.eye(2), np.eye(2), np.eye(2))
    cost = QuadraticCost.create(3, Q=np.eye(2), R=np.eye(1))
    with pytest.raises(ShapeError, match="cost"):
        solve_ltv_lqr(np.zeros((4, 2, 2)), np.zeros((4, 2, 1)), cost)
