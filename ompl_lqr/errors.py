"""Typed errors: every bad input is reported with the field and the value that caused it."""
from __future__ import annotations


class OmplLqrError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(OmplLqrError, ValueError):
    """A value given by the user is malformed: wrong shape, NaN, out of range.

    ``field`` names the argument or file field, ``value`` shows what was given.
    """

    def __init__(self, field: str, value: object, reason: str):
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f"{field}: {reason} (got {_short(value)})")


class ShapeError(InputError):
    """An array has the wrong shape."""


class NotFiniteError(InputError):
    """An array holds NaN or infinity."""


class NotPositiveDefiniteError(InputError):
    """A matrix that must be (semi-)definite is not."""


class UncontrollableError(OmplLqrError, ValueError):
    """The pair (A, B) cannot be stabilised, so no LQR exists."""


class ModelError(OmplLqrError):
    """A robot description (URDF or its YAML sidecar) cannot be loaded or is inconsistent."""


class SceneError(InputError):
    """A scene file is malformed or its start/goal lies inside a keep-out."""


class PlanningError(OmplLqrError):
    """Planning failed (no solution in the time budget, invalid start, ...)."""


class SolverError(OmplLqrError):
    """A numerical solver (QP, NLP, Riccati) failed."""


def _short(value: object, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
