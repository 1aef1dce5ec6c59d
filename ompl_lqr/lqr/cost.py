"""The paper's quadratic cost (Eq. costlqr), per stage k = 0..N-1 plus a terminal term:

l(dx, du) = 1/2 dx'Q dx + 1/2 du'R du + du'P dx + q'dx + r'du,   l_N(dx) = 1/2 dx'Q_N dx + q_N'dx.

``P`` is the (nu x nx) cross weight. Constant weights are broadcast over the horizon.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_array, check_symmetric_psd
from ..errors import NotPositiveDefiniteError, ShapeError


def _per_stage(value, n: int, shape: tuple, field: str) -> np.ndarray:
    arr = as_array(value, field)
    if arr.shape == shape:
        return np.broadcast_to(arr, (n,) + shape).copy()
    if arr.shape == (n,) + shape:
        return arr.copy()
    raise ShapeError(field, value, f"expected {shape} or ({n},)+{shape}, got {arr.shape}")


@dataclass
class QuadraticCost:
    """Weights of the finite-horizon cost; arrays indexed by stage k first."""

    Q: np.ndarray
    R: np.ndarray
    QN: np.ndarray
    P: np.ndarray
    q: np.ndarray
    r: np.ndarray
    qN: np.ndarray

    @classmethod
    def create(cls, N: int, Q, R, QN=None, P=None, q=None, r=None, qN=None) -> "QuadraticCost":
        """Build and validate: Q, R may be constant or per stage; Q_N defaults to Q."""
        if N < 1:
            raise ShapeError("N", N, "horizon must be >= 1")
        Q0 = as_array(Q, "Q")
        nx = Q0.shape[-1]
        R0 = as_array(R, "R")
        nu = R0.shape[-1]
        Qs = _per_stage(Q0, N, (nx, nx), "Q")
        Rs = _per_stage(R0, N, (nu, nu), "R")
        Ps = _per_stage(np.zeros((nu, nx)) if P is None else P, N, (nu, nx), "P")
        qs = _per_stage(np.zeros(nx) if q is None else q, N, (nx,), "q")
        rs = _per_stage(np.zeros(nu) if r is None else r, N, (nu,), "r")
        QNa = check_symmetric_psd(Qs[-1] if QN is None else as_array(QN, "QN", (nx, nx)), "QN")
        qNa = np.zeros(nx) if qN is None else as_array(qN, "qN", (nx,))
        for k in range(N):
            Rs[k] = check_symmetric_psd(Rs[k], f"R[{k}]", strict=True)
            Qs[k] = check_symmetric_psd(Qs[k], f"Q[{k}]")
            block = np.block([[Qs[k], Ps[k].T], [Ps[k], Rs[k]]])
            if np.linalg.eigvalsh(block).min() < -1e-10 * max(1.0, np.abs(block).max()):
                raise NotPositiveDefiniteError(f"[[Q, P'], [P, R]][{k}]", block, "not positive semi-definite")
        return cls(Qs, Rs, QNa, Ps, qs, rs, qNa)

    @property
    def N(self) -> int:
        return self.Q.shape[0]

    @property
    def nx(self) -> int:
        return self.Q.shape[1]

    @property
    def nu(self) -> int:
        return self.R.shape[1]

    def stage(self, k: int, dx: np.ndarray, du: np.ndarray) -> float:
        return float(0.5 * dx @ self.Q[k] @ dx + 0.5 * du @ self.R[k] @ du + du @ self.P[k] @ dx
                     + self.q[k] @ dx + self.r[k] @ du)

    def terminal(self, dx: np.ndarray) -> float:
        return float(0.5 * dx @ self.QN @ dx + self.qN @ dx)

    def total(self, dxs: np.ndarray, dus: np.ndarray) -> float:
        """J of a trajectory: dxs (N+1 x nx), dus (N x nu)."""
        return sum(self.stage(k, dxs[k], dus[k]) for k in range(self.N)) + self.terminal(dxs[-1])
