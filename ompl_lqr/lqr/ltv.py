"""Finite-horizon LTV LQR with affine dynamics: the paper's Eqs. rit1-rit3, controlk, controloffset.

dx_{k+1} = A_k dx_k + B_k du_k + g_k;   cost :class:`~ompl_lqr.lqr.cost.QuadraticCost`.
The backward recursion gives V_k(dx) = 1/2 dx'S_k dx + dx's_k + c_k and du_k = K_k dx_k + l_k.

Note on c_k: with V = 1/2 dx'S dx + dx's + c the constant obeys
c_k = c_{k+1} + 1/2 g'S g + s'g - 1/2 h'H^-1 h (h = B'S g + B's + r, H = R + B'S B); the paper's
Eq. rit3 is twice the per-step increment (it drops the 1/2). The tests check ours against the
closed-loop cost and a brute-force KKT solve.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_array
from ..errors import ShapeError, SolverError
from .cost import QuadraticCost


@dataclass(frozen=True)
class LQRSolution:
    """S (N+1, nx, nx), s (N+1, nx), c (N+1,), K (N, nu, nx), l (N, nu)."""

    S: np.ndarray
    s: np.ndarray
    c: np.ndarray
    K: np.ndarray
    l: np.ndarray

    @property
    def N(self) -> int:
        return self.K.shape[0]

    def value(self, dx: np.ndarray, k: int = 0) -> float:
        """Cost-to-go V_k(dx)."""
        return float(0.5 * dx @ self.S[k] @ dx + dx @ self.s[k] + self.c[k])

    def control(self, dx: np.ndarray, k: int) -> np.ndarray:
        """du_k = K_k dx + l_k."""
        return self.K[k] @ dx + self.l[k]


def solve_ltv_lqr(A, B, cost: QuadraticCost, g=None, c_terminal: float = 0.0) -> LQRSolution:
    """Backward Riccati recursion over the horizon N = len(A)."""
    A = as_array(A, "A")
    B = as_array(B, "B")
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ShapeError("A", A.shape, "expected (N, nx, nx)")
    N, nx = A.shape[0], A.shape[1]
    if B.shape[:2] != (N, nx) or B.ndim != 3:
        raise ShapeError("B", B.shape, f"expected ({N}, {nx}, nu)")
    nu = B.shape[2]
    if (cost.N, cost.nx, cost.nu) != (N, nx, nu):
        raise ShapeError("cost", (cost.N, cost.nx, cost.nu), f"expected horizon/sizes {(N, nx, nu)}")
    g = np.zeros((N, nx)) if g is None else as_array(g, "g", (N, nx))

    S = np.empty((N + 1, nx, nx))
    s = np.empty((N + 1, nx))
    c = np.empty(N + 1)
    K = np.empty((N, nu, nx))
    l = np.empty((N, nu))
    S[N], s[N], c[N] = cost.QN, cost.qN, float(c_terminal)
    for k in range(N - 1, -1, -1):
        Ak, Bk, gk, Sn, sn = A[k], B[k], g[k], S[k + 1], s[k + 1]
        SB = Sn @ Bk
        H = cost.R[k] + Bk.T @ SB
        G = cost.P[k] + SB.T @ Ak
        h = SB.T @ gk + Bk.T @ sn + cost.r[k]
        try:
            factor = np.linalg.cholesky(0.5 * (H + H.T))
        except np.linalg.LinAlgError:
            raise SolverError(f"LTV-LQR step {k}: R + B'S B is not positive definite") from None
        K[k] = -_chol_solve(factor, G)
        l[k] = -_chol_solve(factor, h)
        Sk = cost.Q[k] + Ak.T @ Sn @ Ak + G.T @ K[k]
        S[k] = 0.5 * (Sk + Sk.T)
        s[k] = cost.q[k] + Ak.T @ sn + Ak.T @ Sn @ gk + G.T @ l[k]
        c[k] = c[k + 1] + 0.5 * gk @ Sn @ gk + sn @ gk + 0.5 * h @ l[k]
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(s))):
        raise SolverError("LTV-LQR: the Riccati recursion diverged (NaN or infinity)")
    return LQRSolution(S, s, c, K, l)


def _chol_solve(L: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    y = np.linalg.solve(L, rhs)
    return np.linalg.solve(L.T, y)


def simulate_closed_loop(sol: LQRSolution, A, B, g, dx0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll the affine LTV model forward under the LQR policy: (dxs (N+1), dus (N))."""
    N = sol.N
    g = np.zeros((N, A.shape[1])) if g is None else g
    dxs = np.empty((N + 1, A.shape[1]))
    dus = np.empty((N, B.shape[2]))
    dxs[0] = dx0
    for k in range(N):
        dus[k] = sol.control(dxs[k], k)
        dxs[k + 1] = A[k] @ dxs[k] + B[k] @ dus[k] + g[k]
    return dxs, dus
