"""Corridor guidance (planning/guide.py): the centred corridor stays free and gains clearance, the
seeded chain is made of feasible, collision-free LQR edges that fly free, guided samples lie near the
corridor, and the paper's configuration never searches a corridor."""
import numpy as np
import pytest

from _planning_world import problem as di_problem
from ompl_lqr.planning import guide
from ompl_lqr.planning.corridor import find_corridor
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene
from ompl_lqr.scene.clearance import densify_polyline


@pytest.fixture(scope="module")
def narrow():
    return PlanningProblem.from_scene(Scene.load("narrow_passage"))


def _solve(pr, name="lqr_rrtstar_guided", **kw):
    p = pr.make_planner(name, **kw)
    pr.ss.clear()
    pr.ss.setPlanner(p)
    pr.ss.solve(20.0)
    return p


def test_centred_corridor_is_free_keeps_its_ends_and_gains_clearance(narrow):
    ck = narrow.checker
    low, high = guide.position_box(narrow.space, ck)
    c = find_corridor(ck.points_free, ck.segments_free, narrow.start[:3], narrow.goal[:3], low, high,
                      rng=np.random.default_rng(3))
    dense = densify_polyline(c.points, 0.25)
    free = np.ones(3, bool)
    out = guide.centre(dense, ck, low, high, free)
    np.testing.assert_array_equal(out[[0, -1]], dense[[0, -1]])
    assert ck.segments_free(out[:-1], out[1:]).all()
    before = guide._clearance(dense, ck, low, high, free)
    after = guide._clearance(out, ck, low, high, free)
    cap = guide.CLEARANCE_CAP
    assert np.all(np.minimum(after, cap) >= np.minimum(before, cap) - 1e-12)
    # the window has 0.1 m of play: the corridor through it ends up near its middle
    at_wall = out[np.argmin(np.abs(out[:, 0] - 1.5))]
    assert guide._clearance(at_wall[None], ck, low, high, free)[0] > 0.05


def test_seeded_chain_is_feasible_collision_free_and_its_solution_flies_free(narrow):
    p = _solve(narrow, seed=4, stop_on_first=True)
    assert p.iterations == 1 and np.isfinite(p.best_cost)          # the chain itself is the first solution
    sp, nodes = p.space, p.nodes
    chain = nodes.path(p.best_node)
    for a, b in zip(chain[:-1], chain[1:]):
        xs, us = nodes.edges[b]
        again = sp.steer_many(nodes.X[a][None], nodes.X[b][None], sp.local(nodes.X[b]), sp.connect_budget)
        assert again.feasible()[0]                                  # reached, inside the input limits
        np.testing.assert_allclose(again.trajectory(0)[0], xs, atol=1e-12)
        assert p.checker.trajectories_free(xs[None])[0]
        assert np.all(nodes.X[b][sp.rate_indices] == 0.0)           # rest-to-rest edges
    check = p.check_nonlinear()
    assert check["collision_free"] and not check["diverged"]
    assert p.rejected_solutions == 0


def test_guided_solves_repeat_for_a_seed(narrow):
    a = _solve(narrow, seed=7, stop_on_first=True).tree()
    b = _solve(narrow, seed=7, stop_on_first=True).tree()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_guided_samples_lie_near_the_corridor(narrow):
    p = _solve(narrow, seed=1, stop_on_first=True, corridor_spread=0.05)
    g = p._guide
    rng = np.random.default_rng(0)
    d = []
    for _ in range(300):
        x = p.X[0].copy()
        g.place(x, rng, 0.3, p._box[0][p.space.attitude_indices], p._box[1][p.space.attitude_indices])
        d.append(min(_segment_distance(x[:3], a, b) for a, b in zip(g.points[:-1], g.points[1:])))
    d = np.array(d)
    # a 3-D Gaussian of sigma 0.05 m: the distance to the polyline is below 3 sigma (~99.7 % per axis)
    assert np.median(d) < 0.1 and np.mean(d < 0.2) > 0.97


def test_the_papers_configuration_searches_no_corridor(narrow):
    p = narrow.make_planner("lqr_rrtstar", seed=0)
    narrow.ss.clear()
    narrow.ss.setPlanner(p)
    narrow.ss.solve(0.2)
    assert p._guide is None and not p._guide_searched and p.corridor_bias == 0.0 and not p.corridor_seed


def test_guided_planar_system_solves():
    pr = di_problem()
    p = _solve(pr, seed=0, stop_on_first=True, max_attitude_step=None)
    assert np.isfinite(p.best_cost) and p._guide is not None
    xs, _ = p.nodes.dense_path(p.best_node)
    assert pr.checker.trajectories_free(xs[None])[0]


def test_corridor_search_stops_when_told():
    from ompl_lqr.scene.families import make_scene

    pr = PlanningProblem.from_scene(make_scene("window_walls", 2))
    ck = pr.checker
    args = (ck.points_free, ck.segments_free, pr.start[:3], pr.goal[:3], pr.space.low[:3], pr.space.high[:3])
    assert not ck.segments_free(pr.start[None, :3], pr.goal[None, :3])[0]    # no straight way: a real search
    assert find_corridor(*args, rng=np.random.default_rng(0), stop=lambda: True) is None
    assert find_corridor(*args, rng=np.random.default_rng(0)) is not None


def _segment_distance(p, a, b):
    d = b - a
    t = np.clip((p - a) @ d / max(d @ d, 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(a + t * d - p))


def test_guided_among_moving_keep_outs_is_free_at_its_times():
    """On `crossing` the guide's chain and the tree are checked at their arrival times: the solution
    flown at its own times clears the moving keep-out (brute force: every state at its time)."""
    pr = PlanningProblem.from_scene(Scene.load("crossing"))
    p = pr.make_planner("lqr_rrtstar_guided", seed=2, stop_on_first=True)
    pr.ss.clear()
    pr.ss.setPlanner(p)
    pr.ss.solve(20.0)
    assert p.best_node >= 0
    traj = p.solution_trajectory()
    keep = Scene.load("crossing").keepouts
    P, t = densify_polyline(traj.x[:, :3], 0.01, times=traj.t)
    assert np.all(keep.is_free(P, t))
