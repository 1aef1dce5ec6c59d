import numpy as np
import pytest
from ompl import base as ob

from _planning_world import problem
from ompl_lqr.planning.planner import LQRRRTstar
from ompl_lqr.planning.problem import IterationBudget


def _grown_planner(iterations=150, **kw):
    pr = problem()
    p = pr.make_planner("lqr_rrtstar", **kw)
    pr.ss.setPlanner(p)
    while p.n < iterations and p.iterations < 10 * iterations:
        if p.n == 0:
            pr.ss.solve(0.01)
        p.iterate()
    return pr, p


def test_nearest_and_near_match_plain_loops():
    pr, p = _grown_planner()
    sp, n = p.space, p.n
    assert n > 20
    x = sp.sample_uniform(np.random.default_rng(3))
    loc = sp.local(x)
    loop = [0.5 * (p.X[i] - x) @ loc.S @ (p.X[i] - x) for i in range(n)]
    assert p.nearest(x, loc) == int(np.argmin(loop))
    p.gamma = 50.0
    radius = 50.0 * (np.log(n + 1) / (n + 1)) ** (1 / sp.nx)
    ref = sorted(i for i in range(n) if loop[i] <= radius)
    got = sorted(p.near(x, loc).tolist())
    assert got == ref[: p.max_near] if len(ref) <= p.max_near else len(got) == p.max_near
    p.gamma, p.k_nearest = None, 5
    assert sorted(p.near(x, loc).tolist()) == sorted(np.argsort(loop)[:5].tolist())


def test_tree_costs_are_consistent_after_rewiring():
    pr, p = _grown_planner()
    t = p.tree()
    for i in range(1, p.n):
        xs, us = p.edges[i]
        np.testing.assert_allclose(xs[0], t["states"][t["parent"][i]])
        np.testing.assert_allclose(xs[-1], t["states"][i])
        edge = t["cost"][i] - t["cost"][t["parent"][i]]
        assert edge >= 0


def test_full_solve_is_exact_collision_free_and_feasible():
    pr = problem()
    res = pr.solve("lqr_rrtstar", time=2.0)
    assert res.exact and res.status == "Exact solution"
    assert pr.checker.trajectories_free(res.states[None])[0]
    np.testing.assert_allclose(res.states[0], pr.start)
    assert np.linalg.norm(res.states[-1] - pr.goal) <= 0.05
    traj = res.trajectory
    assert traj.kind == "planned"
    # the trajectory is the RK4 closed loop: replaying its controls reproduces its states
    from ompl_lqr.model.discretize import rk4_step
    # exact except the snap onto each node at the end of an edge (reach tolerance)
    gaps = [np.linalg.norm(rk4_step(pr.space.system.f, traj.x[k], traj.u[k], traj.meta["dt"]) - traj.x[k + 1])
            for k in range(len(traj) - 1)]
    assert sum(g > 1e-9 for g in gaps) <= len(traj.meta["nodes"]) - 1
    assert pr.ss.getSolutionPath().check()


def test_seeded_runs_reproduce():
    def run():
        pr = problem()
        p = pr.make_planner("lqr_rrtstar", seed=7)
        pr.ss.setPlanner(p)
        pr.ss.solve(IterationBudget(80).condition(60.0))   # 80 iterations on any load (the cap never binds)
        assert p.iterations == 80
        return p.tree()

    a, b = run(), run()
    assert a["states"].shape == b["states"].shape
    np.testing.assert_array_equal(a["states"], b["states"])
    np.testing.assert_array_equal(a["parent"], b["parent"])


def test_parameters_progress_and_planner_data():
    pr, p = _grown_planner()
    params = p.parameters()
    assert params["goal_bias"] == 0.1 and params["steer_steps"] == 15
    prog = p.progress()
    assert prog["nodes"] == p.n and prog["iterations"] >= p.n - 1
    pd = ob.PlannerData(pr.si)
    p.fill_planner_data(pd)
    assert pd.numVertices() == p.n and pd.numEdges() == p.n - 1
    with pytest.raises(ValueError):
        p.goal_bias = 2.0
    p.clear()
    assert p.n == 0


def test_allocator_and_benchmark_log_every_run_exact_and_collision_free(tmp_path):
    """SimpleSetup's allocator, then ompl.tools.Benchmark with LQR-RRT* (allocator) and RRT-Connect:
    the saved log, parsed into Planner Arena's SQLite database by OMPL's readBenchmarkLog, has every
    run of every planner solved exactly (not approximately, status "Exact solution", correct per
    OMPL's own path check), and every solution path, copied out after each run, starts at the start,
    ends within the goal tolerance and keeps its segments (and LQR-RRT*'s flown edges) off the ball
    (checked with the project's checker and by an independent 1 mm distance test). The budget is a
    cap: both planners return at their first exact solution."""
    import math
    import sqlite3
    from ompl import tools as ot
    from _lqr_reference import polyline_points

    pr = problem()
    pr.ss.setPlannerAllocator(lambda si: pr.make_planner("lqr_rrtstar", seed=1, stop_on_first=True))
    assert str(pr.ss.solve(5.0)) == "Exact solution"
    b = ot.Benchmark(pr.ss, "t")
    b.addPlannerAllocator(lambda si: LQRRRTstar(si, pr.space, pr.checker, name="ours", seed=3, stop_on_first=True))
    b.addPlanner(pr.make_planner("rrtconnect"))
    paths = []

    def copy_out(planner, run):
        path = pr.ss.getProblemDefinition().getSolutionPath()
        states = np.array([pr.space.to_numpy(path.getState(i)) for i in range(path.getStateCount())])
        flown = planner.solution_trajectory().x if isinstance(planner, LQRRRTstar) else None
        paths.append((planner.getName(), states, flown))

    b.setPostRunEvent(copy_out)
    runs = 2
    b.benchmark(ot.Request(maxTime=5.0, maxMem=1024.0, runCount=runs, displayProgress=False,
                           saveConsoleOutput=False, simplify=False))
    log, db = tmp_path / "t.log", tmp_path / "t.db"
    assert b.saveResultsToFile(str(log))
    ot.readBenchmarkLog(str(db), [str(log)], False)
    con = sqlite3.connect(str(db))
    try:
        rows = con.execute(
            "SELECT plannerConfigs.name, runs.solved, runs.approximate_solution, runs.correct_solution, "
            "enums.description FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id "
            "JOIN enums ON enums.name = 'status' AND enums.value = runs.status").fetchall()
    finally:
        con.close()
    assert sorted(r[0] for r in rows) == ["geometric_ours"] * runs + ["geometric_rrtconnect"] * runs
    for name, solved, approximate, correct, status in rows:
        assert (solved, approximate, correct, status) == (1, 0, 1, "Exact solution"), name
    assert sorted(p[0] for p in paths) == ["ours"] * runs + ["rrtconnect"] * runs
    for name, states, flown in paths:
        np.testing.assert_allclose(states[0], pr.start)
        assert math.dist(states[-1], pr.goal) <= 0.05, name
        for X in (states,) if flown is None else (states, flown):
            assert pr.checker.trajectories_free(X[None])[0], name
            clearance = np.linalg.norm(polyline_points(X[:, :2], 1e-3) - [1.0, 1.0], axis=1).min()
            assert clearance >= 0.4, name


def test_printer_to_site_solves_exact_and_the_nonlinear_flight_is_collision_free():
    from ompl_lqr.planning.problem import PlanningProblem
    from ompl_lqr.scene import Scene

    pr = PlanningProblem.from_scene(Scene.load("printer_to_site"))
    res = pr.solve("lqr_rrtstar", time=4.0, seed=2)   # anytime run: every reported solution is flight-checked
    assert res.exact
    assert pr.checker.trajectories_free(res.states[None])[0]
    assert np.linalg.norm(res.states[-1] - pr.goal) <= 0.05
    check = res.progress["nonlinear_check"]
    assert check is not None and check["collision_free"]
    assert pr.checker.trajectories_free(check["states"][None])[0]
    assert check["max_deviation"] < 0.5


def test_incremental_metric_equals_direct_evaluation():
    pr, p = _grown_planner()
    rng, sp = np.random.default_rng(5), p.space
    for _ in range(3):
        x = sp.sample_uniform(rng)
        loc = sp.local(x)
        assert loc.entry >= 0 and p.space.entry(loc.entry).S is loc.S   # the shared-S path is taken
        np.testing.assert_allclose(p.metric_to_all(x, loc), sp.cost_to_go(p.X[: p.n], x, loc),
                                   rtol=1e-9, atol=1e-9)
        for _ in range(20):   # the tree grows: the per-entry rows are extended, not recomputed
            p.iterate()
