"""The local-LQR cache (planning/local_lqr.py): operating points, one dlqr per cell, lookups."""
import numpy as np
import pytest

from _planning_world import space as di_space
from ompl_lqr.planning.space import LQRSpace


@pytest.mark.parametrize("metric", ["attitude_grid", "goal", "sample"])
def test_cached_metric_equals_fresh_dlqr(astrobee, metric):
    from ompl_lqr.model.discretize import series_discretization
    from ompl_lqr.lqr import dlqr

    lo = np.r_[-np.ones(3), -np.pi * np.ones(3), -0.2 * np.ones(6)]
    sp = LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2, steer_steps=5, metric=metric, attitude_bin=0.1)
    goal = np.r_[1.0, 0, 0, 0, 0, 0.4, np.zeros(6)]
    sp.goal_point = goal
    x = np.r_[0.3, 0.2, 0.1, 0.12, -0.27, 0.31, 0.05, 0, 0, 0.01, 0, 0]
    first = sp.local(x)
    again = sp.local(x + np.r_[0.2, 0, 0, 0.01, 0, 0, np.zeros(6)])  # same cell, other state
    op = {"sample": x, "goal": goal, "attitude_grid": np.r_[0, 0, 0, 0.1, -0.3, 0.3, np.zeros(6)]}[metric]
    A, B = sp.dynamics.jacobians(op, np.zeros(6))
    ref = dlqr(*series_discretization(A, B, 0.2), sp.Q, sp.R)
    np.testing.assert_allclose(first.S, ref.S, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(first.K, ref.K, rtol=1e-9, atol=1e-9)
    assert (again.entry == first.entry) == (metric != "sample")
    assert sp.linearizations == (2 if metric == "sample" else 1)


def test_attitude_grid_cells_and_cache_bound(astrobee):
    lo = np.r_[-np.ones(3), -np.pi * np.ones(3), -0.2 * np.ones(6)]
    sp = LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2, steer_steps=5, attitude_bin=0.25,
                  cache_size=3)
    x = np.r_[0.1, 0.2, 0.3, 0.12, -0.13, 0.37, 0.1, 0, 0, 0.02, 0, 0]
    key, x_op = sp.operating_point(x)
    # a plain reference of the cell: the attitude rounded to the bin, at rest, position of the held state
    want = np.r_[sp.project(sp.x_fixed)[:3], np.round(x[3:6] / 0.25) * 0.25, np.zeros(6)]
    np.testing.assert_allclose(x_op, want, atol=1e-15)
    assert key == np.round(x[3:6] / 0.25).astype(np.int64).tobytes()
    locs = [sp.local(x + [0.01 * k, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]) for k in range(5)]
    assert {l.entry for l in locs} == {locs[0].entry} and sp.linearizations == 1
    assert sp.local(x + [0.04, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]) is locs[4]        # kept (newest 3)
    assert sp.local(x) is not locs[0] and sp.local(x).S is locs[0].S                 # evicted, same cell


def test_replace_starts_a_fresh_cache():
    sp = di_space()
    sp.local(np.array([1.0, 1.0, 0, 0]))
    other = sp.replace(dt=0.05)
    assert other.linearizations == 0 and sp.linearizations == 1
    loc = other.local(np.array([1.0, 1.0, 0, 0]))
    assert other.linearizations == 1 and not np.allclose(loc.S, sp.local(np.array([1.0, 1.0, 0, 0])).S)
