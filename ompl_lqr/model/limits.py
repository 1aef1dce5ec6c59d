"""Actuator limits: box bounds on u that controllers can enforce."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_array
from ..errors import InputError


@dataclass(frozen=True)
class ActuatorLimits:
    """``lower <= u <= upper`` element-wise (``inf`` where a channel is unlimited)."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):
        lo = as_array(self.lower, "limits.lower", (None,), allow_nonfinite=True)
        hi = as_array(self.upper, "limits.upper", (lo.size,), allow_nonfinite=True)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise InputError("limits", (lo, hi), "need lower <= upper and no NaN")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def symmetric(cls, *magnitudes) -> "ActuatorLimits":
        """Limits ``-m <= u <= m`` from groups of magnitudes, e.g. (force, torque, joint_torque)."""
        m = np.concatenate([np.atleast_1d(np.asarray(g, dtype=float)) for g in magnitudes])
        if np.any(m <= 0):
            raise InputError("limits", m, "magnitudes must be positive")
        return cls(-m, m)

    @classmethod
    def unlimited(cls, nu: int) -> "ActuatorLimits":
        return cls(np.full(nu, -np.inf), np.full(nu, np.inf))

    @property
    def size(self) -> int:
        return self.lower.size

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.lower, self.upper)

    def contains(self, u: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(u >= self.lower - tol) and np.all(u <= self.upper + tol))
