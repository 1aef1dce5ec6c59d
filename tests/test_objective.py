import numpy as np
import pytest

from _planning_world import problem
from ompl_lqr.planning.objective import LQRObjective, path_cost


def test_motion_cost_is_the_lqr_cost_to_go(rng):
    pr = problem()
    obj = LQRObjective(pr.si, pr.space)
    for _ in range(10):
        a, b = pr.space.sample_uniform(rng), pr.space.sample_uniform(rng)
        sa, sb = pr.space.new_state(pr.si, a), pr.space.new_state(pr.si, b)
        assert obj.motionCost(sa, sb).value() == pytest.approx(pr.space.distance(a, b))
        assert obj.motionCostHeuristic(sa, sb).value() == 0.0
        assert obj.stateCost(sa).value() == 0.0


def test_stock_rrtstar_optimises_the_lqr_objective():
    pr = problem()
    res = pr.solve("rrtstar_lqr", time=1.0)
    assert res.exact
    assert res.cost == pytest.approx(path_cost(pr.space, res.states))
    assert np.isfinite(res.cost) and res.cost > 0
