"""Argument checks shared by every module: shapes, finiteness, definiteness."""
from __future__ import annotations

import numpy as np

from .errors import NotFiniteError, NotPositiveDefiniteError, ShapeError


def as_array(value, field: str, shape: tuple | None = None, *, allow_nonfinite: bool = False) -> np.ndarray:
    """Return ``value`` as a float array of ``shape`` (``None`` entries match any size)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(field, value, f"not a numeric array ({exc})") from None
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "x".join("n" if s is None else str(s) for s in shape) or "scalar"
            raise ShapeError(field, value, f"expected shape {want}, got {arr.shape}")
    if not allow_nonfinite and not np.all(np.isfinite(arr)):
        raise NotFiniteError(field, value, "contains NaN or infinity")
    return arr


def check_symmetric_psd(matrix: np.ndarray, field: str, *, strict: bool = False, tol: float = 1e-10) -> np.ndarray:
    """Check a square matrix is symmetric positive (semi-)definite; return its symmetrised copy."""
    m = np.asarray(matrix, dtype=float)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ShapeError(field, matrix, f"expected a square matrix, got shape {m.shape}")
    scale = max(1.0, float(np.max(np.abs(m)))) if m.size else 1.0
    if not np.allclose(m, m.T, atol=1e-9 * scale):
        raise NotPositiveDefiniteError(field, matrix, "not symmetric")
    sym = 0.5 * (m + m.T)
    eig_min = float(np.linalg.eigvalsh(sym).min()) if sym.size else 0.0
    if (strict and eig_min <= tol * scale) or (not strict and eig_min < -tol * scale):
        kind = "positive definite" if strict else "positive semi-definite"
        raise NotPositiveDefiniteError(field, matrix, f"not {kind} (smallest eigenvalue {eig_min:.3g})")
    return sym
