import numpy as np
import pytest

from _planning_world import checker, problem, space
from ompl_lqr.errors import InputError
from ompl_lqr.planning.problem import PlanningProblem


def test_start_or_goal_in_collision_is_a_typed_error():
    with pytest.raises(InputError, match="start"):
        PlanningProblem(space(), checker(), [1.0, 1.0, 0, 0], [2, 2, 0, 0])
    with pytest.raises(InputError, match="goal"):
        PlanningProblem(space(), checker(), [0, 0, 0, 0], [1.1, 0.9, 0, 0])


def test_goal_region_vectorised_matches_ompl_calls():
    pr = problem()
    X = np.array([[2, 2, 0, 0], [2.03, 2, 0, 0], [2.2, 2, 0, 0]], float)
    sat, dist = pr.goal_region.distances(X)
    assert sat.tolist() == [True, True, False]
    for x, d in zip(X, dist):
        assert pr.goal_region.distanceGoal(pr.space.new_state(pr.si, x)) == pytest.approx(d)


def test_solve_result_fields():
    res = problem().solve("rrtconnect", time=0.5)
    assert res.exact and res.solved and res.tree_size > 0 and res.planning_time > 0
    assert res.trajectory is None and np.isfinite(res.cost)


def test_from_scene_builds_the_base_problem(astrobee):
    from ompl_lqr.scene import Scene

    pr = PlanningProblem.from_scene(Scene.load("printer_to_site"), astrobee)
    assert pr.space.nx == 12 and pr.space.is_fast
    assert pr.checker.resolution < pr.checker.smallest
    np.testing.assert_allclose(pr.start[:3], [0.75, 0, 0])
