"""Timed shortcuts (ompl_lqr/planning/timed_path.py): speed profiles, straight pieces, and the
shortcut search that keeps a timed path free at its times."""
import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.planning.timed_path import (TimedCheck, TimedOptions, TimedPath, path_cost, progress_profile,
                                          straight_piece, timed_shortcut, with_wait)
from ompl_lqr.planning.validity import PositionChecker
from ompl_lqr.scene import EllipsoidSet, Motion

DT = 0.2


@pytest.mark.parametrize("a, b, vmax, acc", [(0.0, 0.0, 0.1, 0.02), (0.05, 0.0, 0.1, 0.02), (0.0, 0.3, 0.5, 0.05),
                                             (0.4, 0.4, 0.5, 0.5), (0.0, 0.0, 2.0, 0.01)])
def test_progress_profile_respects_its_limits(a, b, vmax, acc):
    """From 0 to 1 on the grid, rates within [0, vmax], the given end rates (when reachable), the
    rate changes within accel (finite differences), and the progress is the rate's integral."""
    s, v = progress_profile(a, b, vmax, acc, DT)
    assert s[0] == 0.0 and s[-1] == 1.0 and np.all(np.diff(s) >= -1e-12)
    assert np.all(v >= -1e-12) and np.all(v <= vmax + 1e-12)
    assert np.all(np.abs(np.diff(v)) <= acc * DT + 1e-9)
    # trapezoidal integration of the rate reproduces the progress to second order
    np.testing.assert_allclose(np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)]), s, atol=acc * DT**2)
    # the end rates: the given ones, slowed only by the stretch onto the grid (one factor <= 1)
    stretch = v[0] / a if a else v[-1] / b if b else 1.0
    assert 0.0 < stretch <= 1.0
    np.testing.assert_allclose([v[0], v[-1]], [stretch * a, stretch * b], atol=1e-12)
    with pytest.raises(InputError):
        progress_profile(a, b, 0.0, acc, DT)


def test_straight_piece_flies_from_end_to_end_with_consistent_rates():
    """A robot-like state (position, attitude | velocity, rates): ends kept, the configuration on the
    straight line, rates the finite differences of the configuration, speeds within the cruise."""
    opts = TimedOptions()
    xa = np.zeros(12)
    xb = np.zeros(12)
    xb[:3], xb[5] = [1.0, 0.5, 0.0], 0.8
    P = straight_piece(xa, xb, [0, 1, 2], DT, opts)
    np.testing.assert_allclose(P[0, :6], xa[:6], atol=1e-12)
    np.testing.assert_allclose(P[-1, :6], xb[:6], atol=1e-12)
    frac = P[:, 0] / xb[0]
    np.testing.assert_allclose(P[:, :6], frac[:, None] * xb[:6], atol=1e-12)
    mid = 0.5 * (P[1:, 6:] + P[:-1, 6:])
    np.testing.assert_allclose(np.diff(P[:, :6], axis=0) / DT, mid, atol=opts.accel * DT)
    assert np.linalg.norm(P[:, 6:9], axis=1).max() <= opts.speed + 1e-9
    assert np.abs(P[:, 11]).max() <= opts.rate + 1e-9
    assert np.all(P[0, 6:] == 0) and np.all(np.abs(P[-1, 6:]) < 1e-12)       # rest to rest
    W = with_wait(P, 5, xb)
    assert len(W) == len(P) + 5 and np.all(W[-6:, :6] == P[-1, :6]) and np.all(W[-6:, 6:] == 0)


# a 2-D world (double integrator states [x, y, vx, vy]): a ball crosses the line y = 0 at x = 1
# (it covers (1, 0) for t in [4, 12] s)
CROSSER = EllipsoidSet.from_semi_axes([[1.0, -0.6, 0.0]], [0.3, 0.3, 0.3],
                                      motions=(Motion(np.array([0.0, 20.0]), np.array([[0, 0, 0], [0, 1.5, 0]])),))


def slow_plan():
    """A plan that waits at x = 0.3 until the ball has passed (t = 16 s), then goes on: free at its times."""
    wait = np.tile([0.3, 0.0, 0.0, 0.0], (int(16.0 / DT), 1))
    go_in = np.c_[np.linspace(0.0, 0.3, 11), np.zeros(11), np.full(11, 0.3 / (10 * DT)), np.zeros(11)]
    go_on = np.c_[np.linspace(0.3, 2.0, 41), np.zeros(41), np.full(41, 1.7 / (40 * DT)), np.zeros(41)]
    X = np.vstack([go_in, wait, go_on])
    X[-1, 2:] = 0.0
    return TimedPath(X, 0.0, DT)


def brute_free(P, t0, ells, sub=60):
    worst = np.inf
    for k in range(len(P) - 1):
        s = np.linspace(0, 1, sub + 1)
        pts = np.c_[P[k, :2] + s[:, None] * (P[k + 1, :2] - P[k, :2]), np.zeros(sub + 1)]
        worst = min(worst, float(ells.min_value(pts, t0 + DT * (k + s)).min()))
    return worst


def test_timed_shortcut_keeps_the_path_free_at_its_times_and_cheaper():
    checker = PositionChecker(CROSSER, (0, 1), workspace=([-1, -2, -1], [3, 2, 1]))
    plan = slow_plan()
    assert brute_free(plan.states, 0.0, CROSSER) >= 0
    goal, Q = np.array([2.0, 0, 0, 0]), np.eye(4)
    check = TimedCheck(checker, DT, margin=0.05, moving_margin=0.1)
    out, accepted = timed_shortcut(plan, check, goal, Q, [0, 1], rng=np.random.default_rng(0))
    assert accepted > 0
    X = out.states
    assert path_cost(X, goal, Q, DT) < path_cost(plan.states, goal, Q, DT)
    assert len(X) < len(plan.states)                                  # it arrives earlier
    np.testing.assert_array_equal(X[0], plan.states[0])
    np.testing.assert_allclose(X[-1, :2], goal[:2], atol=1e-12)
    # free at its own times, with the moving margin, under a dense brute force
    assert brute_free(X, 0.0, CROSSER.inflated(0.1)) >= -1e-9
    # the straight flight at cruise speed would have met the ball: the search had to time it
    direct = straight_piece(plan.states[0], plan.states[-1], [0, 1], DT, TimedOptions())
    assert brute_free(direct, 0.0, CROSSER) < 0
