"""Turn sampling (planning/sampling.py): when it applies, and the interpolated attitude."""
import numpy as np

from ompl_lqr.planning.sampling import Turn

ATT, POS = np.array([3, 4, 5]), np.array([0, 1, 2])


def _state(p, a):
    x = np.zeros(12)
    x[POS], x[ATT] = p, a
    return x


def test_turn_applies_only_beyond_the_band():
    start, goal = _state([0, 0, 0], [0, 0, 0]), _state([2, 0, 0], [0, 0, 0.5])
    assert Turn.between(start, goal, ATT, POS, 0.3, 0.5) is not None
    assert Turn.between(start, goal, ATT, POS, 0.6, 0.5) is None        # the band covers it
    assert Turn.between(start, goal, ATT, POS, None, 0.5) is None       # no band: the bounds
    assert Turn.between(start, goal, ATT, POS, 0.3, 0.0) is None        # share 0
    assert Turn.between(start, None, ATT, POS, 0.3, 0.5) is None        # no goal state
    assert Turn.between(start, goal, np.zeros(0, int), POS, 0.3, 0.5) is None


def test_interpolated_attitude_is_the_progress_along_the_leg(rng):
    start, goal = _state([0, 0, 0], [0.1, 0, -1.0]), _state([2, 1, 0], [0.1, 0, 1.0])
    turn = Turn.between(start, goal, ATT, POS, 0.2, 1.0)
    low, high = -np.pi * np.ones(3), np.pi * np.ones(3)
    for _ in range(50):
        x = _state(rng.uniform(-1, 3, 3), np.zeros(3))
        att = turn.attitude(x, POS, 0.2, rng, low, high)
        d = goal[POS] - start[POS]
        lam = min(1.0, max(0.0, float((x[POS] - start[POS]) @ d / (d @ d))))   # plain reference
        assert np.all(np.abs(att - (start[ATT] + lam * (goal[ATT] - start[ATT]))) <= 0.2 + 1e-12)
    tight = turn.attitude(_state([2, 1, 0], np.zeros(3)), POS, 0.2, rng, low, np.array([np.pi, np.pi, 0.9]))
    assert tight[2] <= 0.9                                                # clipped to the bounds
