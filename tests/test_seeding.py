"""Seeding: one run of a long-lived process re-seeds OMPL's RNG generator and numpy."""
import numpy as np
from ompl import util as ou

from ompl_lqr.seeding import seed_run


def _draws():
    rng = ou.RNG()
    return [rng.uniform01() for _ in range(5)]


def test_seed_run_makes_every_later_ompl_rng_repeat():
    seed_run(123)
    first, first_np = _draws(), np.random.random(3)
    seed_run(99)
    other = _draws()
    _draws()                       # more RNGs created in between do not matter
    seed_run(123)
    again, again_np = _draws(), np.random.random(3)
    assert first == again and first != other
    assert np.array_equal(first_np, again_np)


def test_seed_zero_and_big_seeds_are_taken():
    seed_run(0)
    a = _draws()
    seed_run(2**32)                # both map to OMPL seed 1
    assert _draws() == a
