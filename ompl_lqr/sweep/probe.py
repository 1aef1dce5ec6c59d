"""A worker that does (almost) nothing, to measure what the executors and the fork cost per run
(bench/sweep_overhead.py) and to test them without flying missions."""
from __future__ import annotations

import os
import time

from .isolation import call


class ProbeWorker:
    """``run(task)`` -> ``{"task", "pid", "value"}``: ``value = task * 2`` after ``work_s`` seconds of
    sleep, computed in a forked child with ``isolate="fork"``; a task ``"raise"`` raises."""

    def __init__(self, work_s: float = 0.0, isolate: str = "none"):
        self.work_s, self.isolate = float(work_s), isolate
        self.pid = os.getpid()

    def run(self, task):
        if task == "raise":
            raise RuntimeError("the probe was asked to raise")
        outcome = call(self._work, task, isolate=self.isolate)
        return {"task": task, "pid": self.pid, "status": outcome.status, "value": outcome.value}

    def _work(self, task):
        if self.work_s:
            time.sleep(self.work_s)
        return {"doubled": task * 2, "pid": os.getpid()}
