"""Executors: serial and Ray give every task's result; a task that raises comes back through on_error."""
import os

import pytest

from ompl_lqr.sweep.executors import RayExecutor, SerialExecutor
from ompl_lqr.sweep.probe import ProbeWorker


def test_serial_runs_every_task_in_this_process_in_order():
    with SerialExecutor(ProbeWorker, isolate="fork") as ex:
        out = list(ex.map(range(5)))
    assert [r["task"] for r in out] == list(range(5))
    assert all(r["pid"] == os.getpid() and r["value"]["pid"] != os.getpid() for r in out)
    assert [r["value"]["doubled"] for r in out] == [0, 2, 4, 6, 8]


@pytest.mark.slow
def test_ray_spreads_tasks_over_warm_actors_that_fork_per_task():
    with RayExecutor(ProbeWorker, workers=2, isolate="fork", work_s=0.05) as ex:
        out = list(ex.map([*range(12), "raise"], on_error=lambda task, msg: {"task": task, "error": msg}))
        with pytest.raises(Exception, match="asked to raise"):
            list(ex.map(["raise"]))
        # at nice 0, like --serial (Ray's default 15 hands the cores to every other job of the machine)
        assert {os.getpriority(os.PRIO_PROCESS, r["pid"]) for r in out if "pid" in r} == {0}
    results = {r["task"]: r for r in out}
    assert set(results) == {*range(12), "raise"}
    assert all(results[t]["value"]["doubled"] == 2 * t for t in range(12))
    actors = {results[t]["pid"] for t in range(12)}
    assert len(actors) == 2 and os.getpid() not in actors                     # two warm actors, both used
    assert all(results[t]["value"]["pid"] not in actors for t in range(12))   # each task in a fork
    assert "asked to raise" in results["raise"]["error"]


def test_workers_must_be_positive():
    from ompl_lqr.errors import InputError

    with pytest.raises(InputError, match="--workers"):
        RayExecutor(ProbeWorker, workers=0)


def test_an_address_nobody_answers_is_refused_at_once():
    import socket

    from ompl_lqr.errors import InputError

    with socket.socket() as s:            # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(InputError, match="nothing answers"):
        RayExecutor(ProbeWorker, address=f"127.0.0.1:{port}")


@pytest.mark.slow
def test_workers_that_cannot_start_are_an_error_not_a_hang():
    import ray

    from ompl_lqr.errors import OmplLqrError

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)   # one CPU: a second worker never starts
    try:
        with pytest.raises(OmplLqrError, match="did not all start within 3 s"):
            RayExecutor(ProbeWorker, workers=2, start_timeout=3)
    finally:
        ray.shutdown()
