"""``ompl-lqr bench`` on a tiny run (2 planners, 1 run, 0.5 s): the Planner Arena DB has the rows,
every solved path is post-processed, a crashing Python planner does not abort the benchmark."""
from __future__ import annotations

import json
import sqlite3

import numpy as np
import yaml

from ompl_lqr.bench.planners import RunRecord, group_by_objective, guard_solve, summarise
from ompl_lqr.cli import main

from test_plan_command import SMALL_SCENE


def test_group_by_objective():
    g = group_by_objective(["lqr_rrtstar", "rrtstar", "rrtconnect", "rrtstar_lqr"])
    assert g == {"lqr": ["lqr_rrtstar", "rrtstar_lqr"], "path_length": ["rrtstar", "rrtconnect"]}


def test_bench_tiny_run_writes_database(tmp_path):
    scene = tmp_path / "small_test.yaml"
    scene.write_text(yaml.safe_dump(SMALL_SCENE))
    out = tmp_path / "bench"
    rc = main(["bench", "--scenes", str(scene), "--planners", "rrtconnect", "lqr_rrtstar", "--time", "0.5",
               "--runs", "1", "--out", str(out)])
    assert rc == 0
    con = sqlite3.connect(str(out / "benchmark.db"))
    names = {n for (n,) in con.execute("SELECT name FROM plannerConfigs")}
    assert names == {"geometric_rrtconnect", "geometric_lqr_rrtstar"}
    assert con.execute("SELECT count(*) FROM runs").fetchone()[0] == 2
    assert {n for (n,) in con.execute("SELECT name FROM experiments")} == {"small_test-lqr", "small_test-path_length"}
    con.close()
    s = json.loads((out / "summary.json").read_text())
    row = s["scenes"]["small_test"]["rrtconnect"]
    assert row["success_rate"] == 1.0 and row["median_lqr_cost"] > 0 and row["median_control_effort"] > 0
    assert (out / "small_test_benchmark.png").is_file()
    assert (out / "small_test-lqr-lqr_rrtstar.log").is_file() and (out / "small_test-path_length-rrtconnect.log").is_file()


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


def test_summarise_counts_only_exact_runs():
    recs = [RunRecord("e", "a", 0, True, True, np.zeros((2, 2)), 1.0, 0.2, {"lqr_cost": 3.0, "control_effort": 1.0}),
            RunRecord("e", "a", 1, True, False, np.zeros((2, 2)), 1.0, None, {"lqr_cost": 99.0}),
            RunRecord("e", "a", 2, False, False, None, 1.0, None)]
    row = summarise(recs, {})["a"]
    assert row["success_rate"] == 1 / 3
    assert row["median_lqr_cost"] == 3.0 and row["median_first_solution_times"] == 0.2


def test_summarise_counts_runs_stopped_early():
    recs = [RunRecord("e", "a", 0, True, True, np.zeros((2, 2)), 10.0, 0.2, {"lqr_cost": 3.0}),
            RunRecord("e", "a", 1, False, False, None, 0.01, None, ended_early=True)]
    row = summarise(recs, {})["a"]
    assert row["ended_early"] == 1 and row["success_rate"] == 0.5
