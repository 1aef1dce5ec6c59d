"""The goal as LQR-RRT* sees it (planning/goal.py): its target state, its LQR and the node test."""
import numpy as np
from ompl import base as ob

from _planning_world import problem
from ompl_lqr.planning.goal import GoalTarget


def test_region_target_and_vectorised_test():
    pr = problem()
    goal = GoalTarget(pr.goal_region, pr.si, pr.space)
    np.testing.assert_array_equal(goal.x, pr.goal)
    assert goal.local is pr.space.local(pr.goal)
    for x in (pr.goal, pr.goal + [0.03, 0, 0, 0], pr.goal + [0.1, 0, 0, 0]):
        sat, dist = goal.test(x)
        assert sat == (np.linalg.norm(x - pr.goal) <= 0.05) and dist == np.linalg.norm(x - pr.goal)


def test_goal_state_is_tested_through_ompl():
    pr = problem()
    st = pr.space.new_state(pr.si, pr.goal)
    gs = ob.GoalState(pr.si)
    gs.setState(st)
    gs.setThreshold(0.05)
    goal = GoalTarget(gs, pr.si, pr.space)
    np.testing.assert_allclose(goal.x, pr.goal)
    x = pr.goal + [0.2, 0, 0, 0]
    probe = pr.space.new_state(pr.si, x)
    sat, dist = goal.test(x)
    assert (sat, dist) == tuple(gs.isSatisfiedWithDistance(probe)) and not sat
