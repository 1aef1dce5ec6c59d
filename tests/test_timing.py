"""Time-aware planning among moving keep-outs (ompl_lqr/planning/timing.py and its use by LQR-RRT*)."""
import numpy as np
import pytest
from ompl import base as ob

from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.planning.timing import TimedChecker, split_moving, subtree_segments
from ompl_lqr.planning.tree import Tree
from ompl_lqr.planning.validity import PositionChecker
from ompl_lqr.scene import EllipsoidSet
from ompl_lqr.scene.ellipsoid import Motion

import _planning_world as world

DT = 0.1
# a ball that sweeps across the double integrator's world along a piecewise-linear schedule, and a
# static one that stays put (split off and checked the time-free way)
SWEEP = Motion(np.array([0.0, 3.0, 5.0, 9.0]), np.array([[0, 0, 0], [0, 2.2, 0], [1.0, 2.2, 0], [1.0, 0.0, 0]]))
MOVING = EllipsoidSet.from_semi_axes([[0.3, -0.6, 0.0], [2.4, 0.2, 0.0]], [[0.35, 0.2, 0.3], [0.25, 0.25, 0.25]],
                                     rpy=[[0, 0, 0.4], [0, 0, 0]], motions=(SWEEP, None))


def brute_free(ells, P, t0, dt, sub=400):
    """Plain dense-time reference: every segment of the polyline P (N+1, 3), stepped at dt from t0,
    sampled at ``sub`` instants; (free, smallest constraint value)."""
    worst = np.inf
    for k in range(len(P) - 1):
        s = np.linspace(0.0, 1.0, sub + 1)
        pts = P[k] + s[:, None] * (P[k + 1] - P[k])
        worst = min(worst, float(ells.min_value(pts, t0 + (k + s) * dt).min()))
    return worst >= 0.0, worst


def random_edges(rng, m, n):
    """m random edges of n steps (planned double-integrator states) that wander through the world."""
    X = np.zeros((m, n + 1, 4))
    X[:, 0, :2] = rng.uniform([-0.5, -1.0], [2.5, 2.5], (m, 2))
    v = rng.normal(0.0, 0.15, (m, 2))
    for k in range(n):
        v += rng.normal(0.0, 0.05, (m, 2))
        X[:, k + 1, :2] = X[:, k, :2] + v
    return X


def test_split_moving_keeps_the_static_part_for_the_time_free_check():
    static, moving = split_moving(MOVING)
    assert static.names == ("ellipsoid_1",) and not static.has_motion
    assert moving.names == ("ellipsoid_0",) and moving.has_motion
    assert TimedChecker.for_checker(PositionChecker(static, (0, 1)), DT) is None   # nothing moves: no time at all


def test_edge_check_never_says_free_when_a_dense_time_check_collides():
    """The time-aware edge check (moving keep-out in closed form per segment, split at its waypoint
    times) against a brute-force check at 400 instants per step, on many random edges."""
    rng = np.random.default_rng(3)
    checker = PositionChecker(MOVING, position_indices=(0, 1))
    timed = TimedChecker(checker, DT)
    _, moving = split_moving(MOVING)
    X = random_edges(rng, 400, 12)
    t0 = rng.uniform(-1.0, 10.0, len(X))
    fast = timed.moving_values(X, t0).min(axis=1)
    first = timed.first_collision(X, t0)
    agree = 0
    for i in range(len(X)):
        ok, worst = brute_free(moving, checker.positions(X[i]), t0[i], DT)
        assert not (fast[i] >= 0 and not ok), f"edge {i}: fast check says free, brute force collides ({worst})"
        assert fast[i] <= worst + 1e-12                       # the closed form is the true minimum
        assert worst - fast[i] < 1e-3                         # and the dense check approaches it
        if abs(worst) > 1e-3:                                 # away from a graze: the same verdict
            assert (fast[i] >= 0) == ok
            agree += 1
        static_first = checker.__class__(split_moving(MOVING)[0], (0, 1)).first_collision(X[i])
        moving_hits = np.flatnonzero(timed.moving_values(X[i][None], t0[i])[0] < 0)
        expected = min(static_first, moving_hits[0]) if moving_hits.size else static_first
        assert first[i] == expected
    collisions = np.sum(fast < 0)
    assert 40 < collisions < 360 and agree > 350              # a test that exercises both outcomes


def test_padding_past_each_steer_is_not_checked():
    """A batch of steers repeats each end state to the batch's length; the time-aware check stops at
    every steer's own length (the robot is not standing there afterwards)."""
    checker = PositionChecker(MOVING, position_indices=(0, 1))
    timed = TimedChecker(checker, DT)
    X = np.zeros((1, 31, 4))
    X[0, :, 0] = np.linspace(0.0, 0.6, 31)
    X[0, :, 1] = 1.1
    X[0, 11:] = X[0, 10]             # steps = 10; the end state (0.2, 1.1) is swept at t ~ 1.5 s
    t0 = np.array([0.0])
    assert not timed.trajectories_free(X, t0)[0]
    assert timed.trajectories_free(X, t0, steps=np.array([10]))[0]


def test_hold_check_sees_a_keep_out_that_comes_later():
    checker = PositionChecker(MOVING, position_indices=(0, 1))
    timed = TimedChecker(checker, DT)
    goal = np.array([[0.3, 1.6, 0.0, 0.0]])         # swept at t ~ 2.5 s, never again
    assert not timed.hold_free(goal, 0.0)[0]
    assert timed.hold_free(goal, 4.0)[0]


def test_rewire_shift_is_refused_when_the_subtree_would_meet_the_keep_out():
    """A hand-made tree: root -> a -> b, b's edge crosses the sweep's path. Arriving later at a
    moves b's edge into the sweep: rewire_free says no; no shift: nothing to check."""
    checker = PositionChecker(MOVING, position_indices=(0, 1))
    timed = TimedChecker(checker, DT)
    tree = Tree(4, 2, dt=DT)
    loc = type("L", (), {"S": np.eye(4), "K": np.zeros((2, 4)), "entry": 0})()
    def edge(p, q, n):
        xs = np.zeros((n + 1, 4))
        xs[:, :2] = np.linspace(p, q, n + 1)
        return xs, np.zeros((n, 2))
    root = tree.add(np.array([-0.5, 1.1, 0, 0]), -1, 0.0, loc, (np.zeros((1, 4)), np.zeros((0, 2))))
    a = tree.add(np.array([-0.2, 1.1, 0, 0]), root, 1.0, loc, edge([-0.5, 1.1], [-0.2, 1.1], 3))
    b = tree.add(np.array([0.6, 1.1, 0, 0]), a, 2.0, loc, edge([-0.2, 1.1], [0.6, 1.1], 5))
    segments, nodes = subtree_segments(tree, a, checker.positions)
    assert nodes == [a, b] and len(segments[0]) == 5
    assert timed.trajectories_free(tree.edges[b][0][None], tree.time(a))[0]        # at t = 0.3 s the sweep is far
    late = 14                                                                     # a arrives 1.4 s later
    ok, _ = brute_free(split_moving(MOVING)[1], checker.positions(tree.edges[b][0]), tree.time(a) + late * DT, DT)
    assert not ok and not timed.rewire_free(tree, a, tree.step[a] + late)
    assert timed.rewire_free(tree, a, tree.step[a])
    tree.reparent(a, root, edge([-0.5, 1.1], [-0.2, 1.1], 3 + late), 1.0)
    assert tree.step[b] == 3 + late + 5                                            # the subtree moved in time


def moving_problem(start=(0, 0, 0, 0), start_time=0.0):
    checker = PositionChecker(MOVING, position_indices=(0, 1), workspace=([-1, -1, -1], [3, 3, 1]),
                              start_time=start_time)
    return PlanningProblem(world.space(), checker, list(start), [2, 2, 0, 0], goal_tolerance=0.05)


def tree_of(pr, seed=0, nodes=400):
    p = pr.make_planner("lqr_rrtstar", seed=seed)
    pr.ss.setPlanner(p)
    pr.ss.setup()
    p.solve(lambda: p.n >= nodes)
    return p


@pytest.mark.parametrize("start_time", [0.0, 2.0])
def test_every_edge_of_a_grown_tree_is_free_at_its_arrival_times(start_time):
    """After choose-parent, rewires and goal connections, each node's edge (from its parent's
    arrival time) is free under the dense-time brute force, and every goal node holds."""
    pr = moving_problem(start_time=start_time)
    p = tree_of(pr, nodes=400)
    assert p._timed is not None and p.rewires > 0
    tree, moving = p.nodes, split_moving(MOVING)[1]
    assert tree.time(0) == start_time
    for j in range(1, tree.n):
        xs, us = tree.edges[j]
        par = int(tree.parent[j])
        assert tree.step[j] == tree.step[par] + len(us)
        ok, worst = brute_free(moving, p.checker.positions(xs), tree.time(par), tree.dt, sub=40)
        assert ok or worst > -1e-6, f"node {j}: edge collides at its times ({worst})"
    for j in np.flatnonzero(tree.at_goal[: tree.n]):
        t = tree.time(j) + np.linspace(0.0, 30.0, 3001)
        assert moving.min_value(np.repeat(p.checker.positions(tree.X[j])[None], t.size, 0), t).min() >= 0


def test_solution_from_a_moving_start_at_a_start_time():
    """Heading at 0.3 m/s towards the sweep, starting at t0 = 1: an exact solution whose first edge
    leaves the moving state, timed from t0, free at its times (dense brute force)."""
    x0 = np.array([-0.6, 0.6, 0.3, 0.0])
    pr = moving_problem(start=x0, start_time=1.0)
    r = pr.solve("lqr_rrtstar", time=30.0, seed=1, stop_on_first=True)
    assert r.exact
    traj = r.trajectory
    np.testing.assert_array_equal(pr.space.project(traj.x[0]), x0)
    assert traj.t[0] == 1.0 and traj.meta["start_time"] == 1.0
    ok, worst = brute_free(split_moving(MOVING)[1], np.c_[traj.x[:, :2], np.zeros(len(traj))], 1.0,
                           r.trajectory.meta["dt"], sub=40)
    assert ok, worst


def test_an_obstacle_that_never_meets_the_tree_changes_nothing():
    """The time-aware checks give the same verdicts as the time-free ones when the moving keep-out
    stays far away, so the tree is the same, bit for bit."""
    far = EllipsoidSet.from_semi_axes([[20.0, 20.0, 0.0]], [0.3, 0.3, 0.3], names=("far",), motions=(Motion.constant_velocity([0.1, 0, 0]),))
    base = world.OBSTACLE
    trees = []
    for keep in (base, base.union(far)):
        checker = PositionChecker(keep, position_indices=(0, 1), workspace=([-1, -1, -1], [3, 3, 1]))
        pr = PlanningProblem(world.space(), checker, [0, 0, 0, 0], [2, 2, 0, 0], goal_tolerance=0.05)
        trees.append(tree_of(pr, nodes=300))
    assert trees[0]._timed is None and trees[1]._timed is not None
    a, b = trees[0].nodes, trees[1].nodes
    assert a.n == b.n
    for name in ("X", "parent", "cost", "step", "at_goal"):
        np.testing.assert_array_equal(getattr(a, name)[: a.n], getattr(b, name)[: b.n])
