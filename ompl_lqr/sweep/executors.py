"""Where the runs execute: in this process (:class:`SerialExecutor`, ``--serial``) or on Ray actors
(:class:`RayExecutor`: a local Ray instance sized to the machine by default, or a cluster with
``address``). Both take a worker factory (called once per worker: the warm state lives there) and
yield ``worker.run(task)`` results as tasks finish. Nothing here knows what a task is, so the
planner benchmark can hand its runs to the same executors.
"""
from __future__ import annotations

import logging
import os
from collections import deque
from typing import Any, Callable, Iterable, Iterator

from ..errors import InputError, OmplLqrError


class SerialExecutor:
    """Every task in this process, in order, on one worker."""

    name = "serial"

    def __init__(self, factory: Callable[..., Any], *args, **kwargs):
        self.worker = factory(*args, **kwargs)
        self.workers = 1

    def map(self, tasks: Iterable, on_error: Callable[[Any, str], Any] | None = None) -> Iterator:
        for task in tasks:
            yield self.worker.run(task)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Actor:
    """A Ray actor holding one worker (built in the actor process, kept warm across tasks)."""

    def __init__(self, factory, args, kwargs):
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_WARN)
        self.worker = factory(*args, **kwargs)

    def run(self, task):
        return self.worker.run(task)

    def ready(self) -> bool:
        return True


class RayExecutor:
    """Tasks spread over ``workers`` Ray actors (1 CPU each), at most ``queue`` tasks in flight per
    actor: 1 (default) hands a task to an actor when it is free, so the last tasks never wait behind
    a busy actor while another idles (the ~2 ms round trip is nothing against seconds of mission);
    2 or more keep an actor busy through the round trip, for sub-second tasks. Without ``address`` a local Ray instance is started with
    ``workers`` CPUs (default: this machine's); with one, the cluster's CPUs set the default.
    The constructor returns once every actor has built its worker (or raises after
    ``start_timeout`` seconds, e.g. when the cluster's CPUs are busy). An actor that dies is
    restarted by Ray; the tasks it held come back through ``on_error``.

    ``niceness``: the workers' nice value on a local instance. Ray's default is 15 (its workers
    yield the CPU to its own services and to every other process), which on a shared machine hands
    the runs' cores to other people's jobs while ``--serial`` competes at 0: a local sweep runs its
    workers at 0, like any command. A cluster keeps its own setting (``RAY_worker_niceness`` when
    ``ray start``-ing the nodes)."""

    name = "ray"

    def __init__(self, factory: Callable[..., Any], *args, workers: int | None = None, address: str | None = None,
                 queue: int = 1, log_to_driver: bool = False, start_timeout: float = 600.0, niceness: int = 0,
                 **kwargs):
        ray = _import_ray()
        if workers is not None and int(workers) < 1:
            raise InputError("--workers", workers, "must be at least 1")
        self._started = False
        if not ray.is_initialized():
            if address:
                _check_reachable(address)
            try:
                local = {} if address else {"num_cpus": workers or os.cpu_count(),
                                            "_system_config": {"worker_niceness": int(niceness)}}
                ray.init(address=address, include_dashboard=False, log_to_driver=log_to_driver,
                         logging_level=logging.INFO if log_to_driver else logging.WARNING, **local)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise OmplLqrError(f"Ray: cannot {'join ' + address if address else 'start'} "
                                   f"({str(exc).strip().splitlines()[0]})") from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = int(workers or cpus)
        self.queue = max(1, int(queue))
        actor = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=0)(_Actor)
        self.actors = [actor.remote(factory, args, kwargs) for _ in range(self.workers)]
        try:   # every worker built (its process started, the code imported) before the first task
            ray.get([a.ready.remote() for a in self.actors], timeout=start_timeout)
        except ray.exceptions.RayActorError as exc:
            self.close()
            raise OmplLqrError(f"Ray: a worker could not start ({_ray_message(exc)})") from None
        except ray.exceptions.GetTimeoutError:
            free = ray.available_resources().get("CPU", 0)
            self.close()
            raise OmplLqrError(f"Ray: {self.workers} workers did not all start within {start_timeout:g} s (the "
                               f"cluster has {cpus} CPUs, {free:g} free now: are they busy with other jobs?)") from None

    def map(self, tasks: Iterable, on_error: Callable[[Any, str], Any] | None = None) -> Iterator:
        """Results as they finish; a task whose actor died or raised gives ``on_error(task, message)``
        (or raises when ``on_error`` is None)."""
        import ray

        todo = iter(tasks)
        flying: dict = {}
        idle = deque(i for _ in range(self.queue) for i in range(self.workers))   # spread first, then queue
        while True:
            while idle:
                task = next(todo, None)
                if task is None:
                    break
                i = idle.popleft()
                flying[self.actors[i].run.remote(task)] = (i, task)
            if not flying:
                return
            (ref,), _ = ray.wait(list(flying), num_returns=1)
            i, task = flying.pop(ref)
            idle.append(i)
            try:
                result = ray.get(ref)
            except (ray.exceptions.RayActorError, ray.exceptions.RayTaskError) as exc:
                if on_error is None:
                    raise
                result = on_error(task, _ray_message(exc))
            yield result

    def close(self) -> None:
        import ray

        for a in getattr(self, "actors", []):
            ray.kill(a)
        self.actors = []
        if self._started and ray.is_initialized():
            ray.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """A ``host:port`` (or ``ray://host:port``) address must answer at once: Ray itself retries an
    unreachable head for minutes before it gives up. ``auto`` and other forms go to Ray."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host:
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise InputError("--address", address, f"nothing answers there ({exc.strerror or exc}); is the Ray head "
                         "running (ray start --head)?") from None


def _import_ray():
    try:
        import ray
    except ImportError:
        raise OmplLqrError("Ray is not installed (a dependency of ompl-lqr: pip install 'ray>=2.9'), or run with --serial") from None
    return ray


def _ray_message(exc: Exception) -> str:
    import ray

    if isinstance(exc, ray.exceptions.RayActorError):
        return "the worker died while running it (Ray restarted the worker)"
    lines = [line for line in str(exc).strip().splitlines() if line.strip()]
    return (lines[-1] if lines else type(exc).__name__)[:300]
