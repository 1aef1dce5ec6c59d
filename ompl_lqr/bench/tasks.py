"""One planner-benchmark run as a task for the sweep's executors (:mod:`ompl_lqr.sweep.executors`):
``ompl-lqr bench`` hands every (scene, view, planner, run) to a :class:`BenchWorker`, in this
process (the default) or on Ray workers (``--workers N`` / ``--address``).

A task runs in a fork of its worker (:func:`ompl_lqr.sweep.isolation.call`): OMPL's RNG is seeded
for the run (``seed + run``; LQR-RRT*'s numpy stream gets the same), the scene's problem is built,
one ``ompl.tools.Benchmark`` experiment of one run is benchmarked and its plan post-processed and
flown-checked (:mod:`.flown`); the result is the run's :class:`~.planners.RunRecord` and the text
of its annotated one-run OMPL log, which the driver writes under ``run_logs/`` and merges into one
log per experiment and planner (:func:`.arena_log.merge_logs`) before building ``benchmark.db``.
So a run's content does not depend on which worker ran it, nor in which order, nor on the runs
before it in the same process: with budgets that are not wall-clock (``--iterations`` for
LQR-RRT*, planners that end by themselves such as RRT-Connect), a Ray benchmark's database equals
a serial one's apart from timings and host fields (tests/test_bench_tasks.py). The log's text
travels back to the driver, so the workers need no shared filesystem; a scene given as a file
must be readable on every node (shipped scene names always are).
"""
from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

# OMPL's log header gives the process's first RNG seed, which a long-lived process may have drawn
# from the clock before anything seeded it; the run was seeded with --seed + run, and its log
# says the benchmark's --seed (as a serial bench in a fresh process always did)
SEED_LINE = re.compile(r"^\d+ is the random seed$", re.M)


@dataclass(frozen=True)
class BenchTask:
    scene: str             # shipped name or YAML path
    view: str
    group: str             # experiment group (objective, or "control")
    planner: str
    run: int               # the run's index among the planner's runs of this experiment
    seed: int              # the benchmark's --seed
    max_time: float
    iterations: int | None
    smoother: str = "shortcut"
    reference: str = "path"
    refine: bool = False   # LQ-refine every kept flight (planning/refine.py)

    @property
    def label(self) -> str:
        return f"{self.scene} {self.view} {self.planner} run {self.run}"


@dataclass
class BenchRun:
    """What a task gives back: its record and the annotated one-run OMPL log."""

    task: BenchTask
    experiment: str
    record: object          # planners.RunRecord
    log_text: str
    seconds: float          # wall time of the run in its worker (benchmark + post-processing)
    worker: int = 0         # the worker's process id


class BenchWorker:
    """A benchmark worker: ``run(task) -> BenchRun`` in a fork (``isolate="fork"``, default) of
    this warm process (ompl, pinocchio and the scenes' robots imported once)."""

    def __init__(self, isolate: str = "fork"):
        self.isolate = isolate

    def run(self, task: BenchTask) -> BenchRun:
        from ..errors import OmplLqrError
        from ..sweep.isolation import call

        warm(task)
        outcome = call(run_task, task, isolate=self.isolate)
        if outcome.status != "ok":
            raise OmplLqrError(f"benchmark run {task.label} failed: {outcome.message}")
        return outcome.value


def warm(task: BenchTask) -> None:
    """Fill, in the worker, the caches a run would otherwise fill in its fork: the planner's file
    and, for a stock planner, its declared parameters, read from a probe planner whose RNG takes a
    seed from OMPL's generator. A probe made after the run's re-seed would shift every later RNG of
    the run, so a run's result would depend on what its worker had done before (seen: the serial
    driver had probed rrtconnect, a fresh Ray worker had not)."""
    from ..planning import ompl_params, registry

    cfg = registry.load_config(task.planner)
    if not cfg.is_ours:
        ompl_params.declared(cfg.planner[3:], cfg.planner[:2])


def run_task(task: BenchTask) -> BenchRun:
    """The run itself (module doc); in the forked child."""
    import os
    import time

    from ..seeding import seed_run
    from .flown import annotate_log, postprocess_records
    from .planners import run_experiment
    from .scenes import load_scene, planning_problem

    t0 = time.perf_counter()
    seed_run(task.seed + task.run)
    scene = load_scene(task.scene)
    with tempfile.TemporaryDirectory(prefix="ompl-lqr-bench-") as tmp:
        log_path = Path(tmp) / "run.log"
        experiment, records = run_experiment(task.scene, task.view, task.group, [task.planner], task.seed,
                                             task.max_time, 1, log_path, first_run=task.run,
                                             iterations=task.iterations)
        postprocess_records(planning_problem(scene, task.view), scene.keepouts, records, task.seed, task.smoother,
                            task.reference, refine=task.refine)
        annotate_log(log_path, records)
        text = SEED_LINE.sub(f"{task.seed} is the random seed", log_path.read_text(), count=1)
    (record,) = records
    return BenchRun(task, experiment, record, text, time.perf_counter() - t0, os.getppid())


def make_executor(workers: int | None = None, address: str | None = None, isolate: str = "fork"):
    """A serial executor (no ``workers``, no ``address``) or a Ray one of :class:`BenchWorker`-s."""
    from ..sweep.executors import RayExecutor, SerialExecutor

    if workers is None and address is None:
        return SerialExecutor(BenchWorker, isolate=isolate)
    return RayExecutor(BenchWorker, isolate=isolate, workers=workers, address=address)
