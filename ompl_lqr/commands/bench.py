"""Benchmark the planners (ompl.tools.Benchmark) on the shipped scenes; every solved path is smoothed
and LQR re-timed the same way, and the table reports the re-timed LQR cost and control effort.

Writes into --out: <scene>-<objective>.log (OMPL benchmark logs), benchmark.db (Planner Arena
SQLite: open it at plannerarena.org or with ompl's plannerarena), <scene>_benchmark.png (success
rate, time to first solution, cost over time) and summary.json (the per-planner table).
"""
from __future__ import annotations

from pathlib import Path

from . import argtypes


def add_arguments(parser) -> None:
    from ..bench.planners import DEFAULT_PLANNERS

    parser.add_argument("--scenes", nargs="+", default=["printer_to_site"],
                        help="scene names or YAML files (default printer_to_site)")
    parser.add_argument("--planners", nargs="+", default=list(DEFAULT_PLANNERS),
                        help=f"planner configurations (default: {' '.join(DEFAULT_PLANNERS)})")
    parser.add_argument("--time", type=argtypes.positive, default=10.0, help="time per run [s] (default 10)")
    parser.add_argument("--runs", type=argtypes.positive_int, default=20, help="runs per planner (default 20)")
    parser.add_argument("--out", default="runs/bench", help="output directory (default runs/bench)")
    parser.add_argument("--smoother", default="shortcut", choices=("shortcut", "ompl", "lqr", "none"),
                        help="post-processing smoother applied to every planner's path")


def format_table(results: dict) -> str:
    lines = []
    for scene, table in results.items():
        lines.append(f"{scene}:")
        lines.append(f"  {'planner':18s} {'success':>8s} {'t_first[s]':>10s} {'LQR cost':>10s} {'effort':>9s} "
                     f"{'settle[s]':>9s} {'clear[m]':>8s}")
        for name, row in table.items():
            def f(key, fmt="{:.3g}"):
                v = row.get(f"median_{key}")
                return fmt.format(v) if v is not None else "-"
            lines.append(f"  {name:18s} {row['success_rate']:8.2f} {f('first_solution_times'):>10s} "
                         f"{f('lqr_cost'):>10s} {f('control_effort'):>9s} {f('settling_time'):>9s} "
                         f"{f('min_clearance', '{:.3f}'):>8s}")
    return "\n".join(lines)


def run(args) -> int:
    from ..bench.planners import run_benchmark
    from ..output_dir import check_output_dir
    from ..planning import registry
    from ..scene.scene import Scene

    check_output_dir(args.out)
    for name in args.planners:      # every named file read (and checked) before the first run
        registry.load_config(name)
    for scene in args.scenes:
        Scene.load(scene)
    results = run_benchmark(args.scenes, args.planners, args.time, args.runs, Path(args.out), args.seed,
                            args.smoother)
    print(format_table(results))
    print(f"-> {args.out}/ (benchmark.db, logs, plots, summary.json)")
    return 0
