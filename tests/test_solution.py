"""What LQR-RRT* hands out (planning/solution.py): trajectory, nonlinear flight, goal-set pruning,
OMPL path and planner data."""
import numpy as np
from ompl import base as ob

from _planning_world import problem
from ompl_lqr.planning import solution


def _solved():
    """A seeded tree grown by an iteration budget (not wall time: the same tree on any load)."""
    pr = problem()
    p = pr.make_planner("lqr_rrtstar", seed=1)
    pr.ss.setPlanner(p)
    pr.ss.solve(ob.PlannerTerminationCondition(lambda: True))   # set-up only: root and goal
    while p.best_node < 0 and p.iterations < 2000:
        budget = iter(range(200))
        pr.ss.solve(ob.PlannerTerminationCondition(lambda: next(budget, None) is None))
    assert p.best_node >= 0
    return pr, p


def test_trajectory_flight_and_ompl_views():
    pr, p = _solved()
    t, i = p.nodes, p.best_node
    traj = solution.solution_trajectory(t, pr.space, i, "name")
    xs, us = t.dense_path(i)
    np.testing.assert_array_equal(traj.x, pr.space.embed(xs))
    assert traj.meta["nodes"] == t.path(i) and traj.kind == "planned"
    assert traj.meta["cost"] == t.cost[i] and traj.meta["planner"] == "name"
    chain = t.path(i)
    flown, _ = pr.space.track_nonlinear(t.X[0], t.edge_target[chain[1:]], [len(t.edges[j][1]) for j in chain[1:]])
    check = solution.fly_nonlinear(t, pr.space, pr.checker, i)
    np.testing.assert_array_equal(check["states"], flown)
    assert check["max_deviation"] == np.linalg.norm(flown - xs, axis=1).max()   # double integrator: linear
    path, states = solution.ompl_path(pr.si, pr.space, t, i)
    assert path.getStateCount() == len(xs) == len(states)
    pd = ob.PlannerData(pr.si)
    kept = solution.fill_planner_data(pd, pr.si, pr.space, t)
    assert pd.numVertices() == t.n == len(kept) and pd.numEdges() == t.n - 1


def test_cheapest_verified_drops_rejected_goal_nodes():
    pr, p = _solved()
    t = p.nodes
    goals = sorted(np.flatnonzero(t.at_goal[: t.n]), key=lambda k: t.cost[k])
    best, rejected = solution.cheapest_verified(t, np.inf, lambda i: i != goals[0])
    assert rejected == 1 and not t.at_goal[goals[0]]
    assert best == (goals[1] if len(goals) > 1 else -1)
    assert solution.cheapest_verified(t, t.cost[best] if best >= 0 else 0.0, lambda i: True) == (-1, 0)
