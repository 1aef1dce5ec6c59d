"""The Planner Arena database of a benchmark: built from the OMPL logs (``readBenchmarkLog`` +
``computeViews``), and the queries the benchmark's table and plots read back from it."""
from __future__ import annotations

import math
import sqlite3
from pathlib import Path

import numpy as np

from ..atomic import atomic_path

PREFIXES = ("geometric_", "control_")   # how the Benchmark names planners in the database


def build_database(db: Path, logs: list[Path]) -> Path:
    """Planner Arena SQLite database from OMPL benchmark logs (written atomically)."""
    from ompl.tools import computeViews, readBenchmarkLog

    with atomic_path(db) as tmp:
        tmp.unlink()                               # readBenchmarkLog creates the file
        readBenchmarkLog(str(tmp), [str(p) for p in logs], False)
        computeViews(str(tmp), False)
    return db


def config_name(db_name: str) -> str:
    """The DB stores planner names as "geometric_<name>" / "control_<name>"."""
    for prefix in PREFIXES:
        if db_name.startswith(prefix):
            return db_name[len(prefix):]
    return db_name


def _progress_rows(db: Path, query: str) -> list:
    con = sqlite3.connect(str(db))
    try:
        cols = [r[1] for r in con.execute("PRAGMA table_info(progress)")]
        return con.execute(query).fetchall() if "best_cost" in cols else []
    finally:
        con.close()


_JOIN = ("FROM progress JOIN runs ON progress.runid = runs.id JOIN experiments ON runs.experimentid = experiments.id "
         "JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id ")


def first_solution_times_from_db(db: Path) -> dict[tuple[str, str, int], float]:
    """(experiment, planner, run index) -> time of the first finite ``best cost`` progress entry."""
    rows = _progress_rows(db, "SELECT experiments.name, plannerConfigs.name, runs.id, MIN(progress.time) " + _JOIN +
                          "WHERE progress.best_cost IS NOT NULL AND progress.best_cost < 1e300 "
                          "GROUP BY runs.id ORDER BY runs.id")
    out: dict[tuple[str, str, int], float] = {}
    counters: dict[tuple[str, str], int] = {}
    for exp, planner, _, t in rows:
        planner = config_name(planner)
        k = counters.get((exp, planner), 0)
        counters[(exp, planner)] = k + 1
        out[(exp, planner, k)] = float(t)
    return out


def progress_curves(db: Path, grid: np.ndarray) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(experiment, planner) -> (grid, median best cost over runs on the grid) from ``progress``."""
    rows = _progress_rows(db, "SELECT experiments.name, plannerConfigs.name, runs.id, progress.time, "
                          "progress.best_cost " + _JOIN + "ORDER BY runs.id, progress.time")
    per_run: dict[tuple[str, str], dict[int, list]] = {}
    for exp, planner, run, t, c in rows:
        per_run.setdefault((exp, config_name(planner)), {}).setdefault(run, []).append((t, c if c is not None else math.inf))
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
