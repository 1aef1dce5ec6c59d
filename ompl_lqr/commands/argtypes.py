"""argparse ``type=`` converters for the command flags: a bad value is refused while the command line
is parsed (exit 2, one line naming the flag and the value), before any work starts."""
from __future__ import annotations

import argparse
import math

SEED_MAX = 2**32 - 1   # numpy's legacy seed and OMPL's RNG::setSeed (uint_fast32_t, 32 bits portably)


def _number(text: str, kind=float):
    try:
        return kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"{'an integer' if kind is int else 'a number'} expected, "
                                         f"got {text!r}") from None


def seed(text: str) -> int:
    value = _number(text, int)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"a seed must be an integer in [0, {SEED_MAX}] (OMPL's and numpy's "
                                         f"range), got {text!r}")
    return value


def positive(text: str) -> float:
    """A finite number > 0 (a duration, a step, a mass)."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value
