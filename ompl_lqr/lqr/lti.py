"""Infinite-horizon discrete LQR about an operating point (the planner's metric).

Solves the DARE  S = A'SA + Q - (B'SA + P)'(R + B'SB)^-1 (B'SA + P)  by the structure-preserving
doubling algorithm (quadratic convergence), after checking that (A, B) is stabilisable.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_array, check_symmetric_psd
from ..errors import NotPositiveDefiniteError, ShapeError, SolverError, UncontrollableError


@dataclass(frozen=True)
class InfiniteHorizonLQR:
    """u = K dx with K (nu x nx); cost-to-go 1/2 dx'S dx."""

    K: np.ndarray
    S: np.ndarray

    def value(self, dx: np.ndarray) -> float:
        return float(0.5 * dx @ self.S @ dx)


def check_stabilizable(A: np.ndarray, B: np.ndarray, tol: float = 1e-8) -> None:
    """PBH test on every eigenvalue with |lambda| >= 1: rank [A - lambda I, B] must be n."""
    n = A.shape[0]
    scale = max(1.0, np.abs(A).max(), np.abs(B).max())
    for lam in np.linalg.eigvals(A):
        if abs(lam) < 1.0 - 1e-9:
            continue
        M = np.hstack([A - lam * np.eye(n), B])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= tol * scale:
            raise UncontrollableError(
                f"(A, B) is not stabilisable: the mode at eigenvalue {lam:.6g} cannot be controlled "
                f"(smallest singular value of [A - lambda I, B] is {sv[-1]:.3g})")


def dlqr(A, B, Q, R, P=None, *, max_iter: int = 100, tol: float = 1e-13) -> InfiniteHorizonLQR:
    """Discrete infinite-horizon LQR for cost sum 1/2 (x'Qx + u'Ru + 2 u'Px)."""
    A = as_array(A, "A")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ShapeError("A", A, "expected a square matrix")
    n = A.shape[0]
    B = as_array(B, "B")
    if B.ndim != 2 or B.shape[0] != n:
        raise ShapeError("B", B, f"expected shape ({n}, nu)")
    m = B.shape[1]
    Q = check_symmetric_psd(as_array(Q, "Q", (n, n)), "Q")
    R = check_symmetric_psd(as_array(R, "R", (m, m)), "R", strict=True)
    P = np.zeros((m, n)) if P is None else as_array(P, "P", (m, n))
    check_stabilizable(A, B)

    Rinv_P = np.linalg.solve(R, P)
    Abar = A - B @ Rinv_P
    Qbar = Q - P.T @ Rinv_P
    if np.linalg.eigvalsh(0.5 * (Qbar + Qbar.T)).min() < -1e-10 * max(1.0, np.abs(Q).max()):
        raise NotPositiveDefiniteError("[[Q, P'], [P, R]]", (Q, P, R), "not positive semi-definite")
    Ak, Gk, Hk = Abar, B @ np.linalg.solve(R, B.T), Qbar
    eye = np.eye(n)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        WA = np.linalg.solve(W, Ak)
        WG = np.linalg.solve(W, Gk)
        H_next = Hk + Ak.T @ Hk @ WA
        Gk = Gk + Ak @ WG @ Ak.T
        Ak = Ak @ WA
        converged = np.abs(H_next - Hk).max() <= tol * max(1.0, np.abs(H_next).max())
        Hk = 0.5 * (H_next + H_next.T)
        if converged:
            break
    else:
        raise SolverError(f"DARE: the doubling iteration did not converge in {max_iter} steps")
    S = Hk
    K = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A + P)
    if not np.all(np.isfinite(K)):
        raise SolverError("DARE: the solution is not finite")
    return InfiniteHorizonLQR(K, S)
