"""Success benchmark: how often, and how fast, each planner finds a first exact solution.

For every scene (a shipped name or ``family:seed``, :func:`ompl_lqr.scene.families.make_scene`),
planner (a registry name) and seed, one solve that stops at the first exact solution, under a
wall-clock cap or, for load-independent comparisons, an iteration budget. A row per scene and
planner: successes, median and max first-solution time, and for our planner the median iterations
and tree size. ``bench/planner_success.py`` is the command line.

Seeds: our planner takes the run's seed (its own numpy Generator, so a run repeats in any process);
OMPL's planners draw from the process-wide RNG, seeded once per process (:func:`~ompl_lqr.seeding.seed_everything`),
so their runs repeat for the same command and order. Stock planners stop at the first exact solution
through an exact-solution termination condition and an infinite cost threshold (RRT* stops when
its solution satisfies the objective); ours through ``stop_on_first``. An "iteration"
of a stock planner is one evaluation of its termination condition (once per loop of RRT/RRT*).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..planning import registry
from ..planning.planner import LQRRRTstar
from ..planning.problem import PlanningProblem
from .scenes import load_scene


@dataclass
class Run:
    scene: str
    planner: str
    seed: int
    exact: bool
    time: float            # s to the first exact solution (nan when none)
    iterations: int | None   # None: not counted (a stock planner under a wall-clock cap)
    nodes: int


@dataclass
class Row:
    scene: str
    planner: str
    runs: list = field(default_factory=list)

    @property
    def successes(self) -> int:
        return sum(r.exact for r in self.runs)

    def summary(self) -> dict:
        ok = [r for r in self.runs if r.exact]
        times = [r.time for r in ok]
        return {"scene": self.scene, "planner": self.planner, "success": self.successes, "runs": len(self.runs),
                "median_time": float(np.median(times)) if times else math.nan,
                "max_time": float(max(times)) if times else math.nan,
                "median_iterations": float(np.median([r.iterations for r in ok])) if ok and ok[0].iterations is not None
                else math.nan,
                "median_nodes": float(np.median([r.nodes for r in ok])) if ok else math.nan}


def run_one(problem: PlanningProblem, planner: str, seed: int, cap: float, iterations: int | None = None) -> tuple:
    """(exact, time to the first exact solution, iterations, nodes) of one solve that stops at the
    first exact solution, within ``cap`` seconds or ``iterations`` loop iterations (a stock
    planner's iterations are counted only under an iteration budget, else None)."""
    from ompl import base as ob

    cfg = registry.load_config(planner)
    ss = problem.ss
    ss.clear()
    objective = registry.make_objective(cfg, problem.si, problem.space)
    if not cfg.is_ours:   # any solution satisfies it: optimising planners (RRT*) stop at their first
        objective.setCostThreshold(ob.Cost(math.inf))
    ss.setOptimizationObjective(objective)
    p = problem.make_planner(planner, **({"seed": seed, "stop_on_first": True} if cfg.is_ours else {}))
    ss.setPlanner(p)
    ss.setup()
    count = [0]
    ours = isinstance(p, LQRRRTstar)

    def budget_spent() -> bool:   # ours: its own iterations (the corridor search is not one); stock: loops
        count[0] += 1
        return (p.iterations if ours else count[0] - 1) >= iterations

    limit = ob.PlannerTerminationCondition(budget_spent) if iterations else ob.timedPlannerTerminationCondition(cap)
    ptc = ob.plannerOrTerminationCondition(limit, ob.exactSolnPlannerTerminationCondition(ss.getProblemDefinition()))
    t0 = time.perf_counter()
    status = ss.solve(ptc)
    elapsed = time.perf_counter() - t0
    exact = str(status) == "Exact solution"
    if ours:
        pg = p.progress()
        first = pg["first_solution_time"]
        return exact, (first if exact and first is not None else math.nan), pg["iterations"], p.n
    pd = ob.PlannerData(problem.si)
    p.getPlannerData(pd)
    return exact, (elapsed if exact else math.nan), (count[0] - 1 if iterations else None), int(pd.numVertices())


def benchmark(scenes, planners, seeds, cap: float = 10.0, iterations: int | None = None, report=None) -> list[Row]:
    """Every scene x planner x seed (module doc); ``report(run)`` is called after each run."""
    rows = []
    for spec in scenes:
        problem = PlanningProblem.from_scene(load_scene(spec))
        for name in planners:
            row = Row(spec, name)
            for seed in seeds:
                exact, t, it, nodes = run_one(problem, name, seed, cap, iterations)
                row.runs.append(Run(spec, name, seed, exact, t, it, nodes))
                if report is not None:
                    report(row.runs[-1])
            rows.append(row)
        del problem
    return rows


def markdown(rows: list[Row], budget: str) -> str:
    """The table: one line per scene and planner."""
    out = [f"| scene | planner | exact ({budget}) | median first solution | max | median iterations | median nodes |",
           "|---|---|---|---|---|---|---|"]
    for row in rows:
        s = row.summary()
        fmt = lambda v, spec: "-" if not math.isfinite(v) else format(v, spec)   # noqa: E731
        out.append(f"| {s['scene']} | {s['planner']} | {s['success']}/{s['runs']} | {fmt(s['median_time'], '.3f')} s "
                   f"| {fmt(s['max_time'], '.2f')} s | {fmt(s['median_iterations'], '.0f')} | {fmt(s['median_nodes'], '.0f')} |")
    return "\n".join(out) + "\n"
