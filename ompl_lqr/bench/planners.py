"""Planner benchmark: ``ompl.tools.Benchmark`` on the benchmark scenes (:mod:`.scenes`), the
Planner Arena database, and every exact plan flown through the same post-processing (:mod:`.flown`).

OMPL's Benchmark runs all planners of one experiment on one SimpleSetup under one objective, so each
scene (and view: :data:`.scenes.VIEWS`) gives one experiment per group: ``<scene>-lqr`` (LQR-RRT*,
RRT* with the LQR cost, BIT*, ...), ``<scene>-path_length`` (stock RRT*, RRTConnect) and
``<scene>-control`` (OMPL's kinodynamic planners on :class:`~ompl_lqr.planning.kinodynamic.KinodynamicProblem`);
the swept view's experiments are ``<scene>+swept-<group>``. Every run is a task (:mod:`.tasks`)
run in its own fork, in this process or on Ray workers, with its own one-run log; the logs are
merged per experiment and planner (:func:`.arena_log.merge_logs`) into one SQLite database.

What the Benchmark cannot record we measure in its events (docs/planning.md, 'OMPL 2.0.1 from Python'):
* ``PostRunEvent`` custom columns are not saved, so the solved path of every run is copied out in
  the event, post-processed afterwards and written into the log as run attributes (:mod:`.flown`);
* our Python planner cannot declare progress properties: :class:`ProgressSampler` samples its
  ``best_cost`` / ``iterations`` every ``timeBetweenUpdates`` through the termination condition it
  polls, and the samples become the log's progress rows (:mod:`.arena_log`);
* an exception inside a Python planner aborts ``benchmark()``: our planner's ``solve`` is wrapped
  so an error becomes a CRASH status for that run (logged), not a lost benchmark.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_json
from ..errors import OmplLqrError
from .database import build_database, first_solution_times_from_db, progress_curves
from .scenes import BENCH_SCENES, DEFAULT_VIEWS, load_scene, planning_problem, views_of
from .summary import summarise

log = logging.getLogger(__name__)

MAX_MEM_MB = 4096.0   # ot.Request maxMem: past it the Benchmark stops every further run at once
UPDATE_PERIOD = 0.05  # s, ot.Request timeBetweenUpdates (progress sampling)
DEFAULT_PLANNERS = ("lqr_rrtstar", "lqr_rrtstar_guided", "rrtstar", "rrtstar_lqr", "informed_rrtstar", "bitstar",
                    "rrtconnect", "oc_rrt", "oc_est", "oc_kpiece1")
CONTROL = "control"   # the group of OMPL control planners (their own SimpleSetup)


@dataclass
class RunRecord:
    """One benchmark run as we saw it in the events."""

    experiment: str
    planner: str
    run: int
    solved: bool
    exact: bool
    states: np.ndarray | None
    time: float
    first_solution_time: float | None
    post: dict = field(default_factory=dict)
    ended_early: bool = False     # unsolved and stopped long before max_time (the Benchmark's memory cap)
    view: str = "motion"
    ours: bool = False
    trajectory: object = None     # the planner's own timed trajectory (LQR-RRT*, control planners)
    progress: list | None = None  # LQR-RRT*: sampled progress rows (dicts of flown.PROGRESS_COLUMNS)
    final: dict = field(default_factory=dict)     # LQR-RRT*: best_cost, iterations at the end
    settings: dict = field(default_factory=dict)  # LQR-RRT*: its parameters (Planner Arena settings)
    flown: object = None          # the flown (re-timed) trajectory, after post-processing


class ProgressSampler:
    """OMPL's progress thread for a Python planner: while ``solve`` polls its termination condition,
    every ``period`` seconds the planner's best cost and iteration count are recorded (a Python
    planner cannot declare progress properties; docs/planning.md)."""

    def __init__(self, planner, period: float = UPDATE_PERIOD):
        self.planner, self.period = planner, float(period)
        self.rows: list[dict] = []
        self._t0, self._next = 0.0, math.inf

    def start(self) -> None:
        self.rows = []
        self._t0, self._next = time.perf_counter(), self.period

    def sample(self, t: float) -> None:
        p = self.planner
        self.rows.append({"time": t, "best cost": p.best_cost if math.isfinite(p.best_cost) else None,
                          "iterations": int(p.iterations)})

    def wrap(self, ptc, budget=None):
        """``ptc`` polled with sampling; with ``budget`` (an IterationBudget) it also stops the
        planner at the budget's count."""
        sampler = self

        class Polled:
            def __call__(self):
                t = time.perf_counter() - sampler._t0
                if t >= sampler._next:
                    sampler.sample(t)
                    sampler._next = (math.floor(t / sampler.period) + 1) * sampler.period
                return (budget is not None and budget()) or ptc()

            eval = __call__

        return Polled()


def guard_solve(planner, sampler: ProgressSampler | None = None, iterations: int | None = None) -> None:
    """Make an exception in a Python planner's ``solve`` a CRASH status instead of aborting Benchmark;
    with ``sampler``, the termination condition it polls also samples its progress, and with
    ``iterations`` it also ends the run after that many planner iterations (load-independent)."""
    from ompl import base as ob

    from ..planning.problem import IterationBudget

    inner = planner.solve

    def solve(ptc):
        if sampler is not None:
            sampler.start()
            ptc = sampler.wrap(ptc, IterationBudget(iterations) if iterations is not None else None)
        try:
            return inner(ptc)
        except Exception as exc:  # noqa: BLE001 - any planner bug must not abort the whole benchmark
            log.error("%s crashed in solve: %s", planner.getName(), exc)
            planner._crashed = repr(exc)
            return ob.PlannerStatus(ob.PlannerStatus.CRASH)

    planner.solve = solve


def experiment_group(name: str) -> str:
    """The experiment a configuration belongs to: its objective, or ``control`` for ``oc.`` planners."""
    from ..planning import registry

    cfg = registry.load_config(name)
    return CONTROL if cfg.is_control else cfg.objective


def group_by_objective(planners) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for name in planners:
        groups.setdefault(experiment_group(name), []).append(name)
    return groups


def experiment_name(scene_name: str, view: str, group: str) -> str:
    return f"{scene_name}-{group}" if view == "motion" else f"{scene_name}+{view}-{group}"


def read_solution(problem, control: bool) -> tuple[np.ndarray | None, object]:
    """(states, timed trajectory or None) of the problem's current solution."""
    if control:
        from ..planning.kinodynamic import path_arrays

        if not problem.ss.haveSolutionPath():
            return None, None
        states, controls = path_arrays(problem.space, problem.ss.getSolutionPath(), problem.dt)
        return states, problem.trajectory(states, controls)
    pdef = problem.ss.getProblemDefinition()
    if not pdef.hasSolution():
        return None, None
    path = pdef.getSolutionPath()
    to_np = problem.space.to_numpy
    return np.array([to_np(path.getState(i)) for i in range(path.getStateCount())]), None


class PlannerExperiment:
    """One Benchmark experiment: a scene view's problem, one group, some planner configurations."""

    def __init__(self, problem, name: str, scene_name: str, view: str, group: str, planners: list[str], seed: int,
                 first_run: int = 0, iterations: int | None = None):
        from ompl import tools as ot

        from ..planning import registry

        self.problem, self.group, self.planners, self.view = problem, group, planners, view
        self.name = name
        self.control = group == CONTROL
        self.seed, self.first_run = int(seed), int(first_run)   # run k of this experiment is run first_run + k
        self.records: list[RunRecord] = []
        self._runs: dict[str, int] = {}
        self._samplers: dict[str, ProgressSampler] = {}
        self._t0 = 0.0
        self.max_time = math.inf
        ss = problem.ss
        ss.clear()
        ss.setOptimizationObjective(registry.make_objective(planners[0], problem.si, problem.space))
        self.bench = ot.Benchmark(ss, self.name)
        self.bench.addExperimentParameter("scene", "VARCHAR(128)", scene_name)
        self.bench.addExperimentParameter("view", "VARCHAR(32)", view)
        self.bench.addExperimentParameter("objective", "VARCHAR(32)", group)
        self._keep = []
        for name in planners:
            ours = registry.load_config(name).is_ours
            planner = problem.make_planner(name, **({"seed": self.seed} if ours else {}))
            if ours:
                self._samplers[name] = ProgressSampler(planner)
                guard_solve(planner, self._samplers[name], iterations)
            self._keep.append(planner)
            self.bench.addPlanner(planner)
        self.bench.setPreRunEvent(self._pre)
        self.bench.setPostRunEvent(self._post)

    def _pre(self, planner) -> None:
        name = planner.getName()
        k = self.first_run + self._runs.get(name, 0)
        if hasattr(planner, "seed"):
            planner.seed = self.seed + k          # a different, reproducible numpy stream per run
        self._t0 = time.perf_counter()

    def _post(self, planner, run) -> None:
        elapsed = time.perf_counter() - self._t0
        name = planner.getName()
        done = self._runs.get(name, 0)
        self._runs[name] = done + 1
        k = self.first_run + done
        states, traj = read_solution(self.problem, self.control)
        exact = bool(self.problem.ss.getProblemDefinition().hasExactSolution())
        rec = RunRecord(self.name, name, k, states is not None, exact, states, elapsed, None, view=self.view,
                        ended_early=not exact and elapsed < 0.5 * self.max_time, trajectory=traj)
        sampler = self._samplers.get(name)
        if sampler is not None:
            self._record_ours(planner, sampler, rec, elapsed)
        if rec.ended_early:
            import resource

            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            log.warning("%s run %d stopped after %.3f s without an exact solution: the Benchmark's memory cap "
                        "(maxMem %.0f MB; peak RSS %.0f MB) was probably hit — stock planners with the Python "
                        "LQR objective grow the process by ~0.1-0.3 GB per 10 s run", name, k, elapsed, MAX_MEM_MB, rss)
        self.records.append(rec)

    @staticmethod
    def _record_ours(planner, sampler: ProgressSampler, rec: RunRecord, elapsed: float) -> None:
        if not sampler.rows or sampler.rows[-1]["time"] < elapsed - 1e-9:
            sampler.sample(elapsed)           # the state at the end of the run
        rec.ours, rec.progress = True, list(sampler.rows)
        rec.first_solution_time = planner.progress().get("first_solution_time")
        rec.final = {"best_cost": planner.best_cost, "iterations": planner.iterations}
        rec.settings = {k: v for k, v in planner.parameters().items()}
        if rec.exact and planner.best_node >= 0:
            rec.trajectory = planner.solution_trajectory()

    def run(self, max_time: float, runs: int, log_path: Path) -> Path:
        from ompl import tools as ot

        self.max_time = float(max_time)
        req = ot.Request(maxTime=float(max_time), maxMem=MAX_MEM_MB, runCount=int(runs),
                         timeBetweenUpdates=UPDATE_PERIOD, displayProgress=False, saveConsoleOutput=False,
                         simplify=False)
        try:
            self.bench.benchmark(req)
            with atomic_path(log_path) as tmp:
                if not self.bench.saveResultsToFile(str(tmp)):
                    raise OSError(f"OMPL could not write the benchmark log {log_path}")
        finally:
            self.close()
        return log_path

    def close(self) -> None:
        """Break the reference cycles (guarded solve closures, events) that nanobind reports as leaks."""
        for planner in self._keep:
            getattr(planner, "__dict__", {}).pop("solve", None)
        self._keep.clear()
        self.bench = None


def run_experiment(spec, view: str, group: str, names: list[str], seed: int, max_time: float, runs: int,
                   log_path: Path, first_run: int = 0, iterations: int | None = None) -> tuple[str, list[RunRecord]]:
    """One Benchmark experiment on a freshly built problem, its log written to ``log_path``:
    (experiment name, records with the paths)."""
    scene = load_scene(spec)
    problem = planning_problem(scene, view)
    if group == CONTROL:
        from ..planning.kinodynamic import KinodynamicProblem

        problem = KinodynamicProblem(problem)
    exp = PlannerExperiment(problem, experiment_name(scene.name, view, group), scene.name, view, group, names, seed,
                            first_run=first_run, iterations=iterations)
    exp.run(max_time, runs, log_path)
    return exp.name, exp.records


def benchmark_tasks(scenes, planners, max_time: float, runs: int, seed: int, views=DEFAULT_VIEWS,
                    smoother: str = "shortcut", reference: str = "path", iterations: int | None = None,
                    refine: bool = False) -> list:
    """Every run of the benchmark as a :class:`~.tasks.BenchTask`, scene by scene, view, group,
    planner, run."""
    from .tasks import BenchTask

    groups = group_by_objective(planners)
    return [BenchTask(str(spec), view, group, name, k, int(seed), float(max_time), iterations, smoother, reference,
                      refine)
            for spec in scenes for view in views_of(load_scene(spec), views)
            for group, names in groups.items() for name in names for k in range(int(runs))]


def run_benchmark(scenes=BENCH_SCENES, planners=DEFAULT_PLANNERS, max_time: float = 10.0, runs: int = 20,
                  out: Path = Path("runs/bench"), seed: int = 1, smoother: str = "shortcut",
                  views=DEFAULT_VIEWS, reference: str = "path", iterations: int | None = None,
                  refine: bool = False, executor=None) -> dict:
    """The whole benchmark (module doc) on ``executor`` (:func:`.tasks.make_executor`; default: in
    this process, a fork per run); returns {scene: summary table}; writes into ``out``: every
    run's annotated OMPL log (``run_logs/``), one merged log per experiment and planner,
    ``benchmark.db``, ``<scene>_benchmark.png`` and ``summary.json`` (with the seconds of runs
    each scene took, summed over workers)."""
    from ..viz.planning_plots import plot_benchmark
    from .arena_log import merge_logs
    from .tasks import make_executor

    out = Path(out)
    (out / "run_logs").mkdir(parents=True, exist_ok=True)
    tasks = benchmark_tasks(scenes, planners, max_time, runs, seed, views, smoother, reference, iterations, refine)
    scene_names = {str(spec): load_scene(spec).name for spec in scenes}
    order = {task: i for i, task in enumerate(tasks)}
    per_scene: dict[str, list] = {name: [] for name in scene_names.values()}
    seconds = {name: 0.0 for name in scene_names.values()}
    parts: dict[Path, list[tuple[int, Path]]] = {}     # merged log -> its runs' logs
    by_worker: dict[int, int] = {}
    with (executor or make_executor()) as ex:
        for done in ex.map(tasks):
            by_worker[done.worker] = by_worker.get(done.worker, 0) + 1
            task, name = done.task, scene_names[done.task.scene]
            stem = f"{done.experiment}-{task.planner}"
            part = out / "run_logs" / stem / f"run_{task.run:04d}.log"
            part.parent.mkdir(parents=True, exist_ok=True)
            part.write_text(done.log_text)
            parts.setdefault(out / f"{stem}.log", []).append((task.run, part))
            per_scene[name].append((order[task], done.record))
            seconds[name] += done.seconds
    logs = [merge_logs([p for _, p in sorted(runs_)], path) for path, runs_ in parts.items()]
    db = build_database(out / "benchmark.db", logs)
    db_first = first_solution_times_from_db(db)
    curves = progress_curves(db, np.linspace(0.0, max_time, 101))
    results = {}
    for name, done_runs in per_scene.items():
        records = [r for _, r in sorted(done_runs, key=lambda d: d[0])]    # in task order, whoever ran them
        table = summarise(records, db_first)
        results[name] = table
        mine = {label: curves[(row["experiment"], row["planner"])] for label, row in table.items()
                if (row["experiment"], row["planner"]) in curves}
        plot_benchmark(table, mine, out / f"{name}_benchmark.png", title=f"{name}: {runs} run(s) x {max_time:g} s")
    write_json(out / "summary.json", {"scenes": results, "planners": list(planners), "time": max_time,
                                      "iterations": iterations, "runs": runs, "seed": seed, "smoother": smoother,
                                      "reference": reference, "refine": refine, "views": list(views), "seconds": seconds,
                                      "executor": ex.name, "workers": ex.workers,
                                      "runs_per_worker": sorted(by_worker.values(), reverse=True),
                                      "database": str(db), "logs": [str(p) for p in logs]})
    return results
