"""A sweep's throughput: the same spec with --serial and on N local Ray workers (docs/benchmarks.md).

    python bench/sweep_throughput.py [SPEC] [N] [OUT]   # default two_part_seeds, 2 workers, out/bench_sweep

Runs the spec twice into OUT/serial and OUT/ray (fresh folders), then prints the wall times (whole
sweep, and without the start of the executor: Ray and its workers), runs per minute, the
throughput ratios, the median run wall time of each, and whether the two tables agree row by row
apart from the timing columns.
"""
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from ompl import util as ou

from ompl_lqr.sweep import SweepSpec, read_results, run_sweep
from ompl_lqr.sweep.metrics import timing_columns


def main(spec_name: str, workers: int, out: Path) -> None:
    ou.setLogLevel(ou.LOG_WARN)
    spec = SweepSpec.load(spec_name)
    timing = timing_columns(spec.kind)
    load0 = os.getloadavg()
    results = {}
    for mode in ("serial", "ray"):
        folder = out / mode
        shutil.rmtree(folder, ignore_errors=True)
        outcome = run_sweep(spec, folder, serial=mode == "serial", workers=workers, progress=False, report=False)
        rows = read_results(folder).to_pylist()
        results[mode] = (outcome, rows)
    print(f"spec {spec.name}: {spec.run_count} runs; load average at start {load0[0]:.2f}, "
          f"at end {os.getloadavg()[0]:.2f}\n")
    print("| executor | workers | wall [s] | of which start [s] | runs/min | runs/min after the start | "
          "median run wall [s] | median run CPU [s] | success |\n|---|---|---|---|---|---|---|---|---|")
    for mode, (o, rows) in results.items():
        walls = [r["wall_time_s"] for r in rows]
        start = getattr(o, "startup_s", 0.0)
        print(f"| {mode} | {o.workers} | {o.wall_time_s:.1f} | {start:.1f} | {60 * len(rows) / o.wall_time_s:.2f} | "
              f"{60 * len(rows) / (o.wall_time_s - start):.2f} | {np.median(walls):.1f} | "
              f"{np.median([r.get('cpu_time_s') or np.nan for r in rows]):.1f} | {o.counts['ok']}/{len(rows)} |")
    (s, _), (r, _) = results["serial"], results["ray"]
    ratio = s.wall_time_s / r.wall_time_s
    steady = (s.wall_time_s - getattr(s, "startup_s", 0.0)) / (r.wall_time_s - getattr(r, "startup_s", 0.0))
    same = [{k: v for k, v in r.items() if k not in timing} for r in results["serial"][1]] == \
           [{k: v for k, v in r.items() if k not in timing} for r in results["ray"][1]]
    print(f"\nthroughput ratio (Ray / serial): {ratio:.2f}x for the whole sweep, {steady:.2f}x after the start; "
          f"rows identical apart from timing columns: {same}")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(args[0] if args else "two_part_seeds", int(args[1]) if len(args) > 1 else 2,
         Path(args[2]) if len(args) > 2 else Path("out/bench_sweep"))
