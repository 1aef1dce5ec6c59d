"""Reference LQR quantities from first principles, for tests that check the library against them.

Nothing here calls ``ompl_lqr``: the Jacobians are central finite differences of a model's
``f_batch`` (all columns in one call), the discretisation is the exact zero-order hold
(``scipy.linalg.expm``; it equals the library's truncated series whenever A^2 = 0, as for a double
integrator or a rigid body at rest with u = 0), the Riccati solution is ``scipy.linalg.
solve_discrete_are`` and the finite-horizon optimum is one least-squares (KKT) solve over the
whole input sequence. The cost convention is the library's: stage 1/2 (x'Qx + u'Ru), V = 1/2 x'Sx.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_discrete_are


def fd_jacobians(f_batch, x, u, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) = df/dx, df/du of ``f_batch(X (m, n), U (m, nu)) -> (m, n)`` at (x, u), central differences."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    n, m = x.size, u.size
    E = eps * np.eye(n + m)
    X = np.vstack([x + E[:, :n], x - E[:, :n]])
    U = np.vstack([u + E[:, n:], u - E[:, n:]])
    F = np.asarray(f_batch(X, U), float)
    J = (F[: n + m] - F[n + m:]).T / (2 * eps)
    return J[:, :n], J[:, n:]


def zoh(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation expm([[A, B], [0, 0]] h)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def double_integrator_step(dim: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """x = [p, v], p'' = u, written out: A_d = [[I, hI], [0, I]], B_d = [[h^2/2 I], [hI]]."""
    I, Z = np.eye(dim), np.zeros((dim, dim))
    return np.block([[I, h * I], [Z, I]]), np.vstack([0.5 * h * h * I, h * I])


def dare(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """(S, K): scipy's DARE solution and the optimal gain u = K x."""
    S = solve_discrete_are(A, B, Q, R)
    K = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    return S, K


def optimal_cost(A, B, Q, R, x0, N: int, QN=None):
    """min over u_0..u_{N-1} of sum_k 1/2 (x_k'Q x_k + u_k'R u_k) + 1/2 x_N'QN x_N, x_{k+1} = A x_k + B u_k.

    Brute force: x = Phi x0 + Gamma u stacked over the horizon, one linear solve of the normal
    equations (no Riccati recursion). ``x0`` (n,) or several (k, n) at once. Returns (cost, states
    (N+1, n), inputs (N, nu)), each with the leading k axis for several x0."""
    n, m = B.shape
    QN = np.zeros((n, n)) if QN is None else QN
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Phi = np.vstack(powers)                                   # ((N+1) n, n)
    Gam = np.zeros(((N + 1) * n, N * m))
    for k in range(1, N + 1):
        for j in range(k):
            Gam[k * n:(k + 1) * n, j * m:(j + 1) * m] = powers[k - 1 - j] @ B
    w = np.zeros((N + 1, n, n))
    w[:N], w[N] = Q, QN
    WGam = np.einsum("kij,kjl->kil", w, Gam.reshape(N + 1, n, N * m)).reshape(Gam.shape)
    WPhi = np.einsum("kij,kjl->kil", w, Phi.reshape(N + 1, n, n)).reshape(Phi.shape)
    Rb = np.kron(np.eye(N), R)
    X0 = np.atleast_2d(np.asarray(x0, float))
    U = np.linalg.solve(Gam.T @ WGam + Rb, -(Gam.T @ WPhi) @ X0.T).T      # (k, N m)
    X = X0 @ Phi.T + U @ Gam.T                                              # (k, (N+1) n)
    Xw = X.reshape(-1, N + 1, n)
    cost = 0.5 * (np.einsum("kti,tij,ktj->k", Xw, w, Xw) + np.einsum("ki,ij,kj->k", U, Rb, U))
    us = U.reshape(-1, N, m)
    if np.ndim(x0) == 1:
        return float(cost[0]), Xw[0], us[0]
    return cost, Xw, us


def lqr_path_cost(states, S_of) -> float:
    """sum_k 1/2 (x_k - x_{k+1})' S(x_{k+1}) (x_k - x_{k+1}): a path's LQR cost-to-go, edge by edge,
    with ``S_of(target)`` the Riccati solution used for that target, in a plain loop."""
    X = np.asarray(states, float)
    total = 0.0
    for a, b in zip(X[:-1], X[1:]):
        d = a - b
        total += 0.5 * float(d @ S_of(b) @ d)
    return total


def polyline_points(P, step: float = 1e-3) -> np.ndarray:
    """Points every <= ``step`` along the polyline P (n, k), end points included (a plain loop)."""
    P = np.asarray(P, float)
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(out)
