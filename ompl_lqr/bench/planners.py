"""Planner benchmark: ``ompl.tools.Benchmark`` on the shipped scenes, the Planner Arena database, and
every solved path through the same smoothing + LQR re-timing (:mod:`ompl_lqr.planning.postprocess`).

OMPL's Benchmark runs all planners of one experiment under one optimisation objective, so each
scene gives one experiment per objective in use (``<scene>-lqr``: LQR-RRT*, RRT* with the LQR cost,
BIT*, ...; ``<scene>-path_length``: stock RRT*, RRTConnect). All experiments go into one log per
scene and one SQLite database (``readBenchmarkLog`` + ``computeViews``: Planner Arena's format).

What the Benchmark cannot record we measure in its events (docs/planning.md, 'OMPL 2.0.1 from Python'):
* ``PostRunEvent`` custom columns are not saved, so the solved path of every run is copied out in
  the event and post-processed afterwards (LQR cost, control effort, settling time, clearance);
* our Python planner cannot declare progress properties, so its time to first solution comes
  from its own ``progress()``; stock planners' from the DB's ``progress`` table (first finite
  ``best cost``), or their run time when they stop at the first solution (RRTConnect);
* an exception inside a Python planner aborts ``benchmark()``: our planner's ``solve`` is wrapped
  so an error becomes a CRASH status for that run (logged), not a lost benchmark.
"""
from __future__ import annotations

import logging
import math
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_json
from ..errors import OmplLqrError

log = logging.getLogger(__name__)

MAX_MEM_MB = 4096.0   # ot.Request maxMem: past it the Benchmark stops every further run at once
DEFAULT_PLANNERS = ("lqr_rrtstar", "rrtstar", "rrtstar_lqr", "informed_rrtstar", "bitstar", "rrtconnect")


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


def guard_solve(planner) -> None:
    """Make an exception in a Python planner's ``solve`` a CRASH status instead of aborting Benchmark."""
    from ompl import base as ob

    inner = planner.solve

    def solve(ptc):
        try:
            return inner(ptc)
        except Exception as exc:  # noqa: BLE001 - any planner bug must not abort the whole benchmark
            log.error("%s crashed in solve: %s", planner.getName(), exc)
            planner._crashed = repr(exc)
            return ob.PlannerStatus(ob.PlannerStatus.CRASH)

    planner.solve = solve


class PlannerExperiment:
    """One Benchmark experiment: a scene's problem, one objective, some planner configurations."""

    def __init__(self, problem, scene_name: str, objective: str, planners: list[str], seed: int):
        from ompl import tools as ot

        from ..planning import registry

        self.problem, self.objective, self.planners = problem, objective, planners
        self.name = f"{scene_name}-{objective}"
        self.seed = int(seed)
        self.records: list[RunRecord] = []
        self._runs: dict[str, int] = {}
        self._t0 = 0.0
        self.max_time = math.inf
        ss = problem.ss
        ss.clear()
        ss.setOptimizationObjective(registry.make_objective(planners[0], problem.si, problem.space))
        self.bench = ot.Benchmark(ss, self.name)
        self.bench.addExperimentParameter("scene", "VARCHAR(128)", scene_name)
        self.bench.addExperimentParameter("objective", "VARCHAR(32)", objective)
        self._keep = []
        for name in planners:
            planner = problem.make_planner(name, **({"seed": self.seed} if registry.load_config(name).is_ours else {}))
            if registry.load_config(name).is_ours:
                guard_solve(planner)
            self._keep.append(planner)
            self.bench.addPlanner(planner)
        self.bench.setPreRunEvent(self._pre)
        self.bench.setPostRunEvent(self._post)

    def _pre(self, planner) -> None:
        name = planner.getName()
        k = self._runs.get(name, 0)
        if hasattr(planner, "seed"):
            planner.seed = self.seed + k          # a different, reproducible numpy stream per run
        self._t0 = time.perf_counter()

    def _post(self, planner, run) -> None:
        elapsed = time.perf_counter() - self._t0
        name = planner.getName()
        k = self._runs.get(name, 0)
        self._runs[name] = k + 1
        pdef = self.problem.ss.getProblemDefinition()
        states = None
        if pdef.hasSolution():
            path = pdef.getSolutionPath()
            to_np = self.problem.space.to_numpy
            states = np.array([to_np(path.getState(i)) for i in range(path.getStateCount())])
        exact = bool(pdef.hasExactSolution())
        first = None
        if hasattr(planner, "progress"):
            first = planner.progress().get("first_solution_time")
        early = not exact and elapsed < 0.5 * self.max_time
        if early:
            import resource

            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            log.warning("%s run %d stopped after %.3f s without an exact solution: the Benchmark's memory cap "
                        "(maxMem %.0f MB; peak RSS %.0f MB) was probably hit — stock planners with the Python "
                        "LQR objective grow the process by ~0.1-0.3 GB per 10 s run", name, k, elapsed, MAX_MEM_MB, rss)
        self.records.append(RunRecord(self.name, name, k, states is not None, exact, states, elapsed, first,
                                      ended_early=early))

    def run(self, max_time: float, runs: int, log_path: Path) -> Path:
        from ompl import tools as ot

        self.max_time = float(max_time)
        req = ot.Request(maxTime=float(max_time), maxMem=MAX_MEM_MB, runCount=int(runs), timeBetweenUpdates=0.05,
                         displayProgress=False, saveConsoleOutput=False, simplify=False)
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


def group_by_objective(planners) -> dict[str, list[str]]:
    from ..planning import registry

    groups: dict[str, list[str]] = {}
    for name in planners:
        groups.setdefault(registry.load_config(name).objective, []).append(name)
    return groups


def build_database(db: Path, logs: list[Path]) -> Path:
    """Planner Arena SQLite database from OMPL benchmark logs (written atomically)."""
    from ompl.tools import computeViews, readBenchmarkLog

    with atomic_path(db) as tmp:
        tmp.unlink()                               # readBenchmarkLog creates the file
        readBenchmarkLog(str(tmp), [str(p) for p in logs], False)
        computeViews(str(tmp), False)
    return db


def _config_name(db_name: str) -> str:
    """The DB stores planner names as "geometric_<name>"."""
    return db_name[len("geometric_"):] if db_name.startswith("geometric_") else db_name


def first_solution_times_from_db(db: Path) -> dict[tuple[str, str, int], float]:
    """(experiment, planner, run index) -> time of the first finite ``best cost`` progress entry."""
    out: dict[tuple[str, str, int], float] = {}
    con = sqlite3.connect(str(db))
    try:
        cols = [r[1] for r in con.execute("PRAGMA table_info(progress)")]
        if "best_cost" not in cols:
            return out
        rows = con.execute(
            "SELECT experiments.name, plannerConfigs.name, runs.id, MIN(progress.time) FROM progress "
            "JOIN runs ON progress.runid = runs.id JOIN experiments ON runs.experimentid = experiments.id "
            "JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id "
            "WHERE progress.best_cost IS NOT NULL AND progress.best_cost < 1e300 "
            "GROUP BY runs.id ORDER BY runs.id").fetchall()
    finally:
        con.close()
    counters: dict[tuple[str, str], int] = {}
    for exp, planner, _, t in rows:
        planner = _config_name(planner)
        k = counters.get((exp, planner), 0)
        counters[(exp, planner)] = k + 1
        out[(exp, planner, k)] = float(t)
    return out


def progress_curves(db: Path, grid: np.ndarray) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(experiment, planner) -> (grid, median best cost over runs on the grid) from ``progress``."""
    con = sqlite3.connect(str(db))
    try:
        cols = [r[1] for r in con.execute("PRAGMA table_info(progress)")]
        if "best_cost" not in cols:
            return {}
        rows = con.execute(
            "SELECT experiments.name, plannerConfigs.name, runs.id, progress.time, progress.best_cost FROM progress "
            "JOIN runs ON progress.runid = runs.id JOIN experiments ON runs.experimentid = experiments.id "
            "JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id ORDER BY runs.id, progress.time").fetchall()
    finally:
        con.close()
    per_run: dict[tuple[str, str], dict[int, list]] = {}
    for exp, planner, run, t, c in rows:
        per_run.setdefault((exp, _config_name(planner)), {}).setdefault(run, []).append((t, c if c is not None else math.inf))
    curves = {}
    for (exp, planner), runs in per_run.items():
        samples = []
        for pts in runs.values():
            t = np.array([p[0] for p in pts])
            c = np.array([p[1] for p in pts], float)
            idx = np.searchsorted(t, grid, side="right") - 1
            samples.append(np.where(idx >= 0, c[np.clip(idx, 0, None)], np.inf))
        curves[(exp, planner)] = (grid, np.median(np.array(samples), axis=0))
    return curves


def postprocess_records(problem, records: list[RunRecord], seed: int, smoother: str) -> None:
    """Smooth + re-time every solved path (the same pipeline for every planner); fills ``post``."""
    from ..planning.postprocess import PostprocessOptions, postprocess

    for r in records:
        if r.states is None or len(r.states) < 2:
            continue
        try:
            out = postprocess(problem, r.states, rng=np.random.default_rng(seed + r.run),
                              options=PostprocessOptions(smoother=smoother))
            r.post = {k: v for k, v in out.summary().items() if k != "smoothing"}
            r.post["smoothing_length_gain"] = out.smoothing.length_gain
        except Exception as exc:  # noqa: BLE001 - one bad path must not lose the table
            log.error("post-processing %s run %d failed: %s", r.planner, r.run, exc)
            r.post = {"error": repr(exc)}


def summarise(records: list[RunRecord], db_first: dict) -> dict:
    """planner -> success rate, first-solution times, median re-timed LQR cost / effort, ..."""
    table: dict[str, dict] = {}
    for r in records:
        first = r.first_solution_time
        if first is None and r.solved:
            first = db_first.get((r.experiment, r.planner, r.run), r.time)
        row = table.setdefault(r.planner, {"experiment": r.experiment, "runs": 0, "exact": 0,
                                           "first_solution_times": [], "lqr_cost": [], "control_effort": [],
                                           "settling_time": [], "min_clearance": [], "smoothing_length_gain": []})
        row["runs"] += 1
        row["exact"] += int(r.exact)
        row["ended_early"] = row.get("ended_early", 0) + int(r.ended_early)
        row["first_solution_times"].append(first if (r.exact and first is not None) else math.inf)
        for key in ("lqr_cost", "control_effort", "settling_time", "min_clearance", "smoothing_length_gain"):
            if r.exact and key in r.post:
                row[key].append(float(r.post[key]))
    for row in table.values():
        row["success_rate"] = row["exact"] / row["runs"] if row["runs"] else 0.0
        for key in ("first_solution_times", "lqr_cost", "control_effort", "settling_time", "min_clearance",
                    "smoothing_length_gain"):
            vals = [v for v in row[key] if np.isfinite(v)]
            row[f"median_{key}"] = float(np.median(vals)) if vals else None
    return table


def _run_experiment(spec, objective: str, names: list[str], seed: int, max_time: float, runs: int,
                    log_path: Path) -> list[RunRecord]:
    """One Benchmark experiment on a freshly built problem; its records (paths included)."""
    from ..planning.problem import PlanningProblem
    from ..scene.scene import Scene

    scene = Scene.load(spec)
    exp = PlannerExperiment(PlanningProblem.from_scene(scene), scene.name, objective, names, seed)
    exp.run(max_time, runs, log_path)
    return exp.records


def _child(conn, *args) -> None:
    try:
        conn.send(("ok", _run_experiment(*args)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(("error", repr(exc)))
    finally:
        conn.close()


def run_isolated(*args) -> list[RunRecord]:
    """:func:`_run_experiment` in a forked child process: stock planners calling the Python LQR
    objective grow the process by ~0.1-0.3 GB per 10 s run (binding-side), and past the Benchmark's
    ``maxMem`` every later run would stop at once; a child per planner returns that memory."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, *args))
    proc.start()
    child.close()
    try:
        status, payload = parent.recv()
    except EOFError:
        status, payload = "error", "the benchmark child process died without a result"
    proc.join()
    if status != "ok":
        raise OmplLqrError(f"benchmark experiment {args[1]} {args[2]} failed: {payload}")
    return payload


def run_benchmark(scenes: list[str], planners: list[str], max_time: float, runs: int, out: Path, seed: int,
                  smoother: str = "shortcut", isolate: bool = True) -> dict:
    """The whole benchmark (module doc); returns {scene: summary table}; writes into ``out``.
    ``isolate``: every planner configuration runs in its own child process (:func:`run_isolated`;
    each starts from the same OMPL RNG state), logs ``<scene>-<objective>-<planner>.log``."""
    from ..planning.problem import PlanningProblem
    from ..scene.scene import Scene
    from ..viz.planning_plots import plot_benchmark

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    logs: list[Path] = []
    per_scene: dict = {}
    for spec in scenes:
        scene = Scene.load(spec)
        records: list[RunRecord] = []
        for objective, names in group_by_objective(planners).items():
            groups = [[n] for n in names] if isolate else [names]
            for group in groups:
                stem = f"{scene.name}-{objective}" + (f"-{group[0]}" if isolate else "")
                log_path = out / f"{stem}.log"
                args = (spec, objective, group, seed, max_time, runs, log_path)
                records.extend(run_isolated(*args) if isolate else _run_experiment(*args))
                logs.append(log_path)
        per_scene[scene.name] = (PlanningProblem.from_scene(scene), records)
    db = build_database(out / "benchmark.db", logs)
    db_first = first_solution_times_from_db(db)
    grid = np.linspace(0.0, max_time, 101)
    curves = progress_curves(db, grid)
    for name, (problem, records) in per_scene.items():
        postprocess_records(problem, records, seed, smoother)
        table = summarise(records, db_first)
        results[name] = table
        mine = {planner: c for (exp, planner), c in curves.items() if exp.startswith(f"{name}-")}
        plot_benchmark(table, mine, out / f"{name}_benchmark.png",
                       title=f"{name}: {runs} run(s) x {max_time:g} s")
    write_json(out / "summary.json", {"scenes": results, "planners": list(planners), "time": max_time,
                                      "runs": runs, "seed": seed, "smoother": smoother,
                                      "database": str(db), "logs": [str(p) for p in logs]})
    return results
