"""One ``--seed`` for every random choice: OMPL's RNG first (once per process), then numpy."""
from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)
_OMPL_SEED: int | None = None


def seed_everything(seed: int) -> np.random.Generator:
    """Seed OMPL (only the first call in a process takes effect, as OMPL allows) and numpy.

    Returns a numpy Generator derived from the same seed for the caller's own sampling.
    """
    global _OMPL_SEED
    seed = int(seed)
    if _OMPL_SEED is None:
        from ompl import util as ou

        ou.RNG.setSeed(max(seed, 1))  # OMPL rejects seed 0
        _OMPL_SEED = seed
    elif _OMPL_SEED != seed:
        log.warning("OMPL was already seeded with %d in this process; keeping it (asked for %d)", _OMPL_SEED, seed)
    np.random.seed(seed % 2**32)
    return np.random.default_rng(seed)



def seed_run(seed: int) -> None:
    """Seed one run of a long-lived process (a sweep worker): OMPL's seed generator and numpy.

    OMPL derives every RNG it creates (each planner, state sampler and path simplifier) from its
    global seed generator, and ``RNG.setSeed`` re-seeds that generator even after seeds were handed
    out (it then prints "Random number generation already started", silenced here). So every OMPL
    RNG a run creates after this call follows ``seed``; RNGs of objects made earlier keep their own
    streams, which is why a sweep runs each run in a fork of its warm worker
    (ompl_lqr/sweep/isolation.py), where no OMPL object of another run exists.
    """
    from ompl import util as ou

    seed = int(seed) % 2**32 or 1
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(seed)
    finally:
        ou.setLogLevel(level)
    np.random.seed(seed)
