"""What a sweep costs per run besides the run itself (docs/benchmarks.md, "Sweeps").

    python bench/sweep_overhead.py [N]     # N trivial runs per row (default 400)

Rows: trivial runs (ProbeWorker) in this process; on 2 local Ray actors (the Ray round trip per
run, with 2 runs queued per actor); a fork per run of a bare worker, and of a warm mission worker
(the 2-part scenario's robot and NMPC controller built: the process size a real worker forks);
plus the one-off costs: starting the local Ray instance and warming a mission worker.
Prints a markdown table (ms per run) and the machine's load average.
"""
import os
import sys
import time

from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.sweep.design import Design
from ompl_lqr.sweep.executors import RayExecutor, SerialExecutor
from ompl_lqr.sweep.isolation import call
from ompl_lqr.sweep.probe import ProbeWorker
from ompl_lqr.sweep.spec import SweepSpec
from ompl_lqr.sweep.workers import MissionWorker


def per_run(executor, n: int) -> float:
    list(executor.map(range(4)))                     # warm: actors up, code imported
    start = time.perf_counter()
    out = list(executor.map(range(n)))
    assert len(out) == n
    return (time.perf_counter() - start) / n * 1e3


def fork_of_warm_mission_worker(n: int) -> tuple[float, float, float]:
    spec = SweepSpec.from_dict({"name": "o", "base": "pyramid_assembly", "set": {"parts": 2}})
    start = time.perf_counter()
    worker = MissionWorker(Design(spec, Scenario.load("pyramid_assembly").to_dict()))
    worker.prepare(next(worker.design.runs()))       # robot loaded, NMPC built (from the disk cache)
    warm = time.perf_counter() - start
    rss = int(open(f"/proc/{os.getpid()}/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    start = time.perf_counter()
    for _ in range(n):
        assert call(len, "ok").status == "ok"
    return (time.perf_counter() - start) / n * 1e3, warm, rss


def main(n: int) -> None:
    load = os.getloadavg()
    rows = []
    with SerialExecutor(ProbeWorker) as ex:
        serial = per_run(ex, n)
    rows.append(("trivial run, --serial (in process)", serial))
    with SerialExecutor(ProbeWorker, isolate="fork") as ex:
        rows.append(("trivial run, --serial, fork per run (bare worker)", per_run(ex, n // 4)))
    start = time.perf_counter()
    with RayExecutor(ProbeWorker, workers=2, queue=2) as ex:
        ray_start = time.perf_counter() - start
        ray = per_run(ex, n)
    rows.append(("trivial run, 2 Ray workers (round trip, 2 queued per worker)", ray))
    with RayExecutor(ProbeWorker, workers=1, queue=1) as ex:
        rows.append(("trivial run, 1 Ray worker, 1 in flight (latency)", per_run(ex, n // 4)))
    fork, warm, rss = fork_of_warm_mission_worker(n // 4)
    rows.append((f"fork per run of a warm mission worker ({rss:.0f} MB resident)", fork))
    print(f"load average at start {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {n} trivial runs per row\n")
    print("| what | ms per run |\n|---|---|")
    for name, ms in rows:
        print(f"| {name} | {ms:.2f} |")
    print(f"| Ray overhead per run (Ray row - serial row) | {ray - serial:.2f} |")
    print(f"\none-off: local Ray start + 2 actors {ray_start:.1f} s; warming a mission worker "
          f"(robot + NMPC from the disk cache) {warm:.2f} s; load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 400)
