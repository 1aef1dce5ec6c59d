"""``ompl-lqr bench`` on tiny runs: the Planner Arena DB has the rows, opens in the ``plannerarena``
package with the flown figures as run attributes and LQR-RRT*'s best cost + progress rows; moving
keep-outs are flown-checked at the trajectory's times; a crashing Python planner does not abort the
benchmark; progress is sampled at the update period."""
from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest
import yaml

from ompl_lqr.bench.planners import ProgressSampler, RunRecord, group_by_objective, guard_solve
from ompl_lqr.bench.summary import summarise
from ompl_lqr.cli import main

from test_plan_command import SMALL_SCENE


def test_group_by_objective():
    g = group_by_objective(["lqr_rrtstar", "rrtstar", "rrtconnect", "rrtstar_lqr", "oc_rrt"])
    assert g == {"lqr": ["lqr_rrtstar", "rrtstar_lqr"], "path_length": ["rrtstar", "rrtconnect"], "control": ["oc_rrt"]}


@pytest.fixture(scope="module")
def tiny_bench(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    scene = tmp / "small_test.yaml"
    scene.write_text(yaml.safe_dump(SMALL_SCENE))
    out = tmp / "bench"
    # LQR-RRT* by an iteration budget (a 0.5 s budget missed the solution under load); --time caps the others
    rc = main(["bench", "--scenes", str(scene), "--planners", "rrtconnect", "lqr_rrtstar", "oc_rrt", "--time", "4",
               "--iterations", "150", "--runs", "2", "--out", str(out)])
    assert rc == 0
    return out


def test_bench_tiny_run_writes_database(tiny_bench):
    out = tiny_bench
    con = sqlite3.connect(str(out / "benchmark.db"))
    names = {n for (n,) in con.execute("SELECT name FROM plannerConfigs")}
    assert names == {"geometric_rrtconnect", "geometric_lqr_rrtstar", "control_oc_rrt"}
    assert con.execute("SELECT count(*) FROM runs").fetchone()[0] == 6
    assert {n for (n,) in con.execute("SELECT name FROM experiments")} == \
        {"small_test-lqr", "small_test-path_length", "small_test-control"}
    # every run's flown figures agree with summary.json's table
    s = json.loads((out / "summary.json").read_text())
    row = s["scenes"]["small_test"]["rrtconnect"]
    assert row["success_rate"] == 1.0 and row["median_lqr_cost"] > 0 and row["median_control_effort"] > 0
    costs = [c for (c,) in con.execute("SELECT runs.flown_lqr_cost FROM runs JOIN plannerConfigs ON "
                                       "runs.plannerid = plannerConfigs.id WHERE plannerConfigs.name = 'geometric_rrtconnect'")]
    assert float(np.median(costs)) == pytest.approx(row["median_lqr_cost"])
    con.close()
    assert (out / "small_test_benchmark.png").is_file() and "small_test" in s["seconds"]
    for log in ("small_test-lqr-lqr_rrtstar", "small_test-path_length-rrtconnect", "small_test-control-oc_rrt"):
        assert (out / f"{log}.log").is_file()


def test_database_opens_in_plannerarena_with_flown_figures_and_our_progress(tiny_bench):
    pytest.importorskip("plannerarena", reason="the test extra (pip install -e .[test]) installs plannerarena")
    from plannerarena.database import load_database

    data = load_database(tiny_bench / "benchmark.db")
    for column in ("flown lqr cost", "flown success", "flown collision", "settling time", "flown min clearance",
                   "best cost", "iterations"):
        assert column in data["attributes"], column
    runs = data["runs"]
    ours = runs.filter(runs["planner"] == "lqr_rrtstar")
    assert ours.height == 2 and ours["best cost"].is_not_null().all() and (ours["iterations"] > 0).all()
    assert set(runs["planner"].cast(str).to_list()) == {"rrtconnect", "lqr_rrtstar", "oc_rrt"}
    progress = data["progress"]
    assert {"best cost", "iterations", "time"} <= set(progress.columns)
    mine = progress.filter(progress["runid"].is_in(ours["id"].to_list()))
    assert mine.height >= 2 * 2                              # samples during each run and at its end
    for rid in ours["id"].to_list():
        p = mine.filter(mine["runid"] == rid).sort("time")
        assert (p["time"].diff().drop_nulls() > 0).all()
        last = p["best cost"].drop_nulls()
        # the final sampled best cost is the run's best cost (same planner state)
        assert last.len() > 0 and last[-1] == pytest.approx(ours.filter(ours["id"] == rid)["best cost"][0])
    assert data["parameters"] == ["objective", "scene", "view"]


def test_moving_keepouts_are_flown_checked(tmp_path):
    out = tmp_path / "bench"
    rc = main(["bench", "--scenes", "crossing", "--planners", "rrtconnect", "--time", "0.3", "--runs", "1",
               "--out", str(out)])
    assert rc == 0
    con = sqlite3.connect(str(out / "benchmark.db"))
    rows = con.execute("SELECT experiments.view, runs.flown_collision, runs.flown_min_clearance, runs.flown_success "
                       "FROM runs JOIN experiments ON runs.experimentid = experiments.id").fetchall()
    con.close()
    assert sorted(r[0] for r in rows) == ["motion", "swept"]
    for view, collision, clearance, success in rows:
        assert bool(collision) == (clearance < 0) and not (collision and success)
    s = json.loads((out / "summary.json").read_text())["scenes"]["crossing"]
    assert set(s) == {"rrtconnect", "rrtconnect+swept"}


def test_guarded_python_planner_crash_is_a_status(tmp_path):
    from ompl import tools as ot

    from ompl_lqr.planning.problem import PlanningProblem
    from ompl_lqr.scene import Scene

    scene = tmp_path / "small_test.yaml"
    scene.write_text(yaml.safe_dump(SMALL_SCENE))
    problem = PlanningProblem.from_scene(Scene.load(scene))
    p = problem.make_planner("lqr_rrtstar")

    def boom():
        raise RuntimeError("boom")

    p.iterate = boom
    guard_solve(p)
    b = ot.Benchmark(problem.ss, "crash")
    b.addPlanner(p)
    b.addPlanner(problem.make_planner("rrtconnect"))
    b.benchmark(ot.Request(maxTime=0.2, maxMem=4096.0, runCount=1, displayProgress=False,
                           saveConsoleOutput=False, simplify=False))
    status = {pe.name: [r.to_dict().get("status ENUM") for r in pe.runs] for pe in b.getRecordedExperimentData().planners}
    assert status["geometric_lqr_rrtstar"] == ["7"]          # CRASH, and the next planner still ran
    assert status["geometric_rrtconnect"] == ["6"]           # EXACT_SOLUTION
    for key in ("solve", "iterate"):
        p.__dict__.pop(key)


def test_progress_sampler_samples_once_per_period(monkeypatch):
    import ompl_lqr.bench.planners as mod

    clock = [0.0]
    monkeypatch.setattr(mod.time, "perf_counter", lambda: clock[0])

    class Fake:
        best_cost, iterations = math.inf, 0

    planner = Fake()
    sampler = ProgressSampler(planner, period=0.05)
    sampler.start()
    polled = sampler.wrap(lambda: False)
    for k in range(1, 101):             # 100 iterations of 4 ms; a solution at iteration 30
        clock[0] = 0.004 * k
        planner.iterations = k
        if k == 30:
            planner.best_cost = 2.5
        assert polled() is False
    times = [r["time"] for r in sampler.rows]
    assert [math.floor(t / 0.05 + 1e-9) for t in times] == list(range(1, 9))    # one per period, the first poll past it
    assert sampler.rows[0]["best cost"] is None and sampler.rows[-1]["best cost"] == 2.5
    assert [r["iterations"] for r in sampler.rows] == [round(t / 0.004) for t in times]


def _rec(run, exact, post=None, **kw):
    return RunRecord("e", "a", run, exact or kw.pop("solved", False), exact, np.zeros((2, 2)) if exact else None,
                     1.0, kw.pop("first", None), post or {}, **kw)


def test_summarise_counts_only_exact_flown_runs():
    recs = [_rec(0, True, {"lqr_cost": 3.0, "control_effort": 1.0, "flown_success": True}, first=0.2),
            _rec(1, True, {"lqr_cost": 99.0, "flown_success": False, "flown_collision": True}, first=0.3),
            _rec(2, False, {"lqr_cost": 7.0}, solved=True),
            _rec(3, False)]
    row = summarise(recs, {})["a"]
    assert row["success_rate"] == 0.5 and row["flown_success_rate"] == 0.25 and row["flown_collisions"] == 1
    assert row["median_lqr_cost"] == 3.0 and row["median_first_solution_times"] == 0.25


def test_summarise_counts_runs_stopped_early_and_compares_to_stock():
    recs = [RunRecord("e", "a", 0, True, True, np.zeros((2, 2)), 10.0, 0.2, {"lqr_cost": 3.0, "flown_success": True}),
            RunRecord("e", "a", 1, False, False, None, 0.01, None, ended_early=True),
            RunRecord("e", "b", 0, True, True, np.zeros((2, 2)), 10.0, 0.2, {"lqr_cost": 4.0, "flown_success": True},
                      ours=True),
            RunRecord("e", "a", 0, True, True, np.zeros((2, 2)), 10.0, 0.2, {"lqr_cost": 2.0, "flown_success": True},
                      view="swept")]
    table = summarise(recs, {})
    assert table["a"]["ended_early"] == 1 and table["a"]["success_rate"] == 0.5
    assert table["b"]["best_stock"] == "a+swept" and table["b"]["cost_to_best_stock"] == pytest.approx(2.0)



def _postprocessed_rrtconnect(name: str, refine: bool = False):
    """(scene, problem, result, record) of one exact RRT-Connect plan on ``name``, post-processed
    the benchmark's way (smoothed, re-timed from the true start, flown-checked; ``refine``: then
    LQ-refined)."""
    from ompl_lqr.bench.flown import postprocess_records
    from ompl_lqr.bench.scenes import load_scene, planning_problem

    scene = load_scene(name)
    pr = planning_problem(scene)
    result = pr.solve("rrtconnect", time=1.0)
    assert result.exact
    rec = RunRecord("e", "rrtconnect", 0, True, True, result.states, 1.0, None)
    postprocess_records(pr, scene.keepouts, [rec], seed=1, smoother="shortcut", refine=refine)
    return scene, pr, result, rec


def test_refined_runs_carry_the_cost_before_and_after_refinement():
    """``--refine``: the run attributes give the kept flight's cost before refinement beside the
    flown (refined) cost; refinement only ever keeps a cheaper free flight."""
    from ompl_lqr.bench.flown import run_attributes

    scene, pr, result, rec = _postprocessed_rrtconnect("moving_start", refine=True)
    row = run_attributes(rec)
    assert row["flown success"] and np.isfinite(row["flown lqr cost unrefined"])
    assert row["flown lqr cost"] <= row["flown lqr cost unrefined"]
    assert (rec.post["route"] == "refined") == (row["flown lqr cost"] < row["flown lqr cost unrefined"])
    plain = _postprocessed_rrtconnect("moving_start")[3]
    assert run_attributes(plain)["flown lqr cost unrefined"] is None

def test_plans_are_flown_from_the_true_moving_start():
    from ompl_lqr.bench.flown import true_start_path

    scene, pr, result, rec = _postprocessed_rrtconnect("moving_start")
    x0 = rec.flown.x[0]
    np.testing.assert_array_equal(pr.space.project(x0), pr.start)          # velocity 0.18 m/s included
    assert np.linalg.norm(pr.space.project(x0)[6:9]) == pytest.approx(0.18)
    assert rec.post["flown_collision"] == (rec.post["flown_min_clearance"] < 0)
    # a path that does not begin at the true start gets it prepended
    moved = true_start_path(pr, result.states[1:])
    np.testing.assert_array_equal(moved[0], pr.start)


def test_a_flight_hit_while_holding_at_the_goal_is_a_flown_collision():
    """drifting_part: the released part drifts onto the goal after a time-free plan has arrived; the
    flight reaches the goal clear of it but cannot hold there: a collision, not a flown success
    (the same criterion as the post-processing rule's ``flown_status``)."""
    from ompl_lqr.planning.postprocess import holds_at_goal

    scene, pr, result, rec = _postprocessed_rrtconnect("drifting_part")
    held = holds_at_goal(rec.flown, scene.keepouts)
    assert rec.post["flown_success"] == (rec.post["retimed_reached"] and held and rec.post["flown_min_clearance"] >= 0)
    assert rec.post["flown_collision"] == (rec.post["flown_min_clearance"] < 0 or not held)
    assert not held and rec.post["flown_collision"] and not rec.post["flown_success"]
    assert rec.post["flown_status"] == "collision" and rec.post["lqr_cost"] == float("inf")
