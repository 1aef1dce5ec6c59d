"""The success benchmark (ompl_lqr/bench/success.py): one run per planner kind, the budget modes and
the table."""
import math

import pytest

from ompl_lqr.bench.success import Row, Run, benchmark, load_scene, markdown, run_one
from ompl_lqr.errors import InputError
from ompl_lqr.planning.problem import PlanningProblem


@pytest.fixture(scope="module")
def narrow():
    return PlanningProblem.from_scene(load_scene("narrow_passage"))


def test_ours_stops_at_its_first_solution_and_reports_iterations(narrow):
    exact, t, iterations, nodes = run_one(narrow, "lqr_rrtstar_guided", seed=0, cap=20.0)
    assert exact and 0 < t < 20.0 and iterations == 1 and nodes > 2


def test_stock_planners_stop_at_their_first_solution(narrow):
    exact, t, iterations, nodes = run_one(narrow, "rrtstar", seed=0, cap=20.0)
    assert exact and t < 19.0 and nodes > 2          # RRT* stopped early: its cost threshold is satisfied
    assert iterations is None                        # not counted under a wall-clock cap
    exact, _, iterations, _ = run_one(narrow, "rrtconnect", seed=0, cap=1e9, iterations=4000)
    assert iterations is not None and 0 <= iterations <= 4000


def test_iteration_budget_counts_our_iterations(narrow):
    exact, t, iterations, _ = run_one(narrow, "lqr_rrtstar", seed=0, cap=1e9, iterations=5)
    assert iterations <= 5
    assert exact or math.isnan(t)


def test_benchmark_rows_and_table():
    rows = benchmark(["bent_tunnel:7"], ["lqr_rrtstar_guided", "rrtconnect"], [0, 1], cap=20.0)
    assert [r.planner for r in rows] == ["lqr_rrtstar_guided", "rrtconnect"]
    assert all(len(r.runs) == 2 for r in rows)
    text = markdown(rows, "20 s")
    assert text.count("\n") == 4 and "bent_tunnel:7 | lqr_rrtstar_guided | 2/2" in text
    empty = Row("x", "y", [Run("x", "y", 0, False, math.nan, 3, 1)])
    assert "| 0/1 | - s | - s | - | - |" in markdown([empty], "1 s")


def test_bad_scene_spec():
    with pytest.raises(InputError, match="family:seed"):
        load_scene("gates:two")
