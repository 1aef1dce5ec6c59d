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


def test_long_leg_with_a_quarter_turn_solves_exactly():
    """A 2.5 m leg with a pi/2 yaw turn (printer_to_site's keep-outs): LQR-RRT* (shipped config,
    seeded) finds an exact solution within a 5 s cap, ends at the turned attitude and its
    trajectory flown on the nonlinear model is collision-free."""
    import yaml
    from ompl_lqr.scene import Scene
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    doc = yaml.safe_load(open(root / "data" / "scenes" / "printer_to_site.yaml"))
    doc["goal"]["position"] = [3.2, 0.3, 0.2]
    doc["goal"]["attitude"] = [0.0, 0.0, float(np.pi / 2)]
    problem = PlanningProblem.from_scene(Scene.from_dict(doc, root / "data" / "scenes", "quarter_turn"))
    assert np.linalg.norm(problem.goal[:3] - problem.start[:3]) == pytest.approx(2.48, abs=0.01)
    r = problem.solve("lqr_rrtstar", time=5.0, seed=0, stop_on_first=True)
    assert r.exact, r.status
    assert abs(r.states[-1][5] - np.pi / 2) <= problem.goal_region.getThreshold()
    flown = r.progress["nonlinear_check"]
    assert flown["collision_free"] and not flown["diverged"]
    assert problem.checker.trajectories_free(r.states[None])[0]


def test_turn_sampling_follows_the_interpolated_attitude(astrobee):
    """With a turn larger than the band, ``interpolated_attitude`` of the samples lie within the band
    of the start->goal attitude interpolated at their position's progress (checked in a plain loop)."""
    import yaml
    from pathlib import Path
    from ompl_lqr.scene import Scene

    root = Path(__file__).resolve().parents[1]
    doc = yaml.safe_load(open(root / "data" / "scenes" / "printer_to_site.yaml"))
    doc["goal"]["attitude"] = [0.0, 0.0, 1.5]
    problem = PlanningProblem.from_scene(Scene.from_dict(doc, root / "data" / "scenes", "turn"), astrobee)
    p = problem.make_planner("lqr_rrtstar", seed=3, goal_bias=0.0, interpolated_attitude=1.0)
    problem.ss.setPlanner(p)
    problem.ss.solve(0.05)
    p0, p1 = problem.start[:3], problem.goal[:3]
    for _ in range(200):
        x = p.sample()
        lam = min(1.0, max(0.0, float((x[:3] - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0)))))
        expected = problem.start[3:6] + lam * (problem.goal[3:6] - problem.start[3:6])
        assert np.all(np.abs(x[3:6] - expected) <= p.attitude_band + 1e-12)


def test_planning_all_16_states_solves_printer_to_site(astrobee):
    """planned="all": the arm joints and rates are planned too (16 states, 8 inputs)."""
    from ompl_lqr.scene import Scene

    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"), astrobee, planned="all")
    assert problem.space.nx == 16
    r = problem.solve("lqr_rrtstar", time=3.0, seed=0, stop_on_first=True)
    assert r.exact, r.status
    assert r.states.shape[1] == 16
    assert np.linalg.norm(r.states[-1][:3] - problem.goal[:3]) <= problem.goal_region.getThreshold()
    assert problem.checker.trajectories_free(r.states[None])[0]
