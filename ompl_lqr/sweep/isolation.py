"""Running one run in a forked child of its warm worker (``isolate: fork``, the default).

Why a fork per run: OMPL's RNG can be re-seeded in a process, but only the RNGs created after the
re-seed follow the new seed (:func:`ompl_lqr.seeding.seed_run`), and state left behind by a run
(a controller's warm start, a payload, an OMPL object) could leak into the next one. A child
forked from the warm worker starts every run from the same memory: the worker's loaded robots and
built controllers (copy-on-write, nothing rebuilt), no trace of earlier runs, whichever worker
runs it and in whichever order. The fork also makes the timeout and a crash safe: a child still
running at ``timeout`` is killed (status "timeout"), a child that dies (a segfault or abort in a
native library) is an "error" row, and the worker lives on. Cost: one fork of a ~300 MB process,
~10-15 ms (docs/benchmarks.md), against seconds per mission.

``isolate: none`` runs in the worker itself (for debugging; no timeout, no protection).
"""
from __future__ import annotations

import multiprocessing
import resource
import signal
from dataclasses import dataclass
from typing import Any, Callable

ISOLATIONS = ("fork", "none")


@dataclass
class Outcome:
    status: str            # ok | error | timeout
    value: Any = None
    message: str = ""
    cpu_s: float | None = None   # CPU time the forked child used (user + system) [s]


def failure_line(exc: BaseException) -> str:
    """``Type: the message on one line`` (:func:`ompl_lqr.errors.one_line`), at most 300 characters."""
    from ..errors import one_line as message

    text = message(exc)
    line = type(exc).__name__ if text == type(exc).__name__ else f"{type(exc).__name__}: {text}"
    return line if len(line) <= 300 else line[:297] + "..."


def call(fn: Callable[[Any], Any], arg, *, isolate: str = "fork", timeout: float | None = None) -> Outcome:
    """``fn(arg)`` as an :class:`Outcome`; exceptions become ``error`` with :func:`failure_line`."""
    if isolate == "none":
        try:
            return Outcome("ok", fn(arg))
        except Exception as exc:  # a run's failure is a row, not the end of the sweep
            return Outcome("error", message=failure_line(exc))
    if isolate != "fork":
        raise ValueError(f"isolate must be one of {ISOLATIONS}, got {isolate!r}")
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    before = _children_cpu()
    child = ctx.Process(target=_child, args=(send, fn, arg), daemon=True)
    child.start()
    send.close()
    try:
        if not receive.poll(timeout):
            outcome = Outcome("timeout", message=f"still running after {timeout:g} s: killed")
        else:
            try:
                status, payload = receive.recv()
                outcome = Outcome("ok", payload) if status == "ok" else Outcome("error", message=payload)
            except EOFError:
                child.join(5.0)
                outcome = Outcome("error", message=_death(child.exitcode))
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
    outcome.cpu_s = _children_cpu() - before   # the worker forks one child at a time
    return outcome


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _child(conn, fn, arg) -> None:
    try:
        result = ("ok", fn(arg))
    except BaseException as exc:  # everything, KeyboardInterrupt included, goes back as one line
        result = ("error", failure_line(exc))
    try:
        conn.send(result)
    finally:
        conn.close()


def _death(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the run's process died ({name}) before reporting"
    return f"the run's process exited (code {code}) before reporting"
