"""Typed errors: every bad input is reported with the field and the value that caused it.

Messages stay short and on one line whatever the input: values are shown by :func:`short`, which
never formats more than a bounded part of a value (a YAML alias bomb or a 50 MB list costs nothing).
The command line maps these classes to exit codes (docs/errors.md).
"""
from __future__ import annotations

import reprlib

MAX_VALUE_CHARS = 120


class OmplLqrError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(OmplLqrError, ValueError):
    """A value given by the user is malformed: wrong shape, NaN, out of range.

    ``field`` names the argument or file field, ``value`` shows what was given.
    """

    def __init__(self, field: str, value: object, reason: str):
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f"{field}: {reason} (got {short(value)})")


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


class RobotFileError(InputError, ModelError):
    """A field of a robot description is malformed or physically impossible (a negative mass, an
    inertia breaking the triangle inequality); ``field`` names the file and the field or link."""


class SceneError(InputError):
    """A scene file is malformed or its start/goal lies inside a keep-out."""


class OutputError(InputError):
    """An output folder cannot be written (an existing file, read-only, full disk)."""


class PlanningError(OmplLqrError):
    """Planning failed (no solution in the time budget, only an approximate one, invalid start, ...)."""


class SolverError(OmplLqrError):
    """A numerical solver (QP, NLP, Riccati) failed."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 6
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = MAX_VALUE_CHARS, MAX_VALUE_CHARS, 40


def short(value: object, limit: int = MAX_VALUE_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters on one line; containers are shown only to a few
    levels and items (reprlib), so formatting cost is bounded whatever the size of ``value``."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a broken __repr__ must not hide the error being reported
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def in_file(exc: InputError, source: str) -> InputError:
    """``exc`` (same class) with ``(in source)`` added to its reason, unless it already names it."""
    if source in exc.reason or source in exc.field:
        return exc
    new = type(exc).__new__(type(exc))
    InputError.__init__(new, exc.field, exc.value, f"{exc.reason} (in {source})")
    return new


def one_line(exc: BaseException) -> str:
    """An exception's message on a single line (newlines and runs of blanks collapsed)."""
    return " ".join(str(exc).split()) or type(exc).__name__
