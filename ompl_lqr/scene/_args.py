"""Argument normalisation shared by the keep-out checkers (points, radii, positive factors)."""
from __future__ import annotations

import numpy as np

from ..validation import as_array
from ..errors import InputError


def as_points(points) -> tuple[np.ndarray, bool]:
    """Points as an (N, 3) array, and whether a single (3,) point was given (results then drop N)."""
    arr = as_array(points, "points")
    if arr.ndim == 1:
        return as_array(arr, "points", (3,))[None], True
    return as_array(arr, "points", (None, 3)), False


def nonnegative(value: float, field: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise InputError(field, value, "must be a finite number >= 0")
    return value


def positive(value: float, field: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise InputError(field, value, "must be a finite positive number")
    return value
