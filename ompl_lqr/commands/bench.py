"""Benchmark the planners (ompl.tools.Benchmark) on the benchmark scenes; every exact plan is
smoothed, LQR re-timed from the true start state and flown-checked against the true (moving)
keep-outs the same way, and the table reports success, first-solution time and the flown
trajectory's LQR cost.

Every run is a task in its own fork: in this process by default, on Ray workers with --workers N
(a local Ray instance) or --address (a cluster); with --iterations (LQR-RRT*) and planners that end
by themselves the database is the same either way, apart from timings and host fields.

Writes into --out: run_logs/<experiment>-<planner>/run_<k>.log (each run's OMPL log) merged into
<experiment>-<planner>.log (OMPL benchmark logs, with the flown figures as
run attributes and LQR-RRT*'s progress rows), benchmark.db (Planner Arena SQLite: open it with the
`plannerarena` package or at plannerarena.org), <scene>_benchmark.png and summary.json (the
per-planner tables and the seconds each scene took; summary.md: the same as Markdown).
"""
from __future__ import annotations

from pathlib import Path

from . import argtypes


def add_arguments(parser) -> None:
    from ..bench.planners import DEFAULT_PLANNERS
    from ..bench.scenes import BENCH_SCENES, DEFAULT_VIEWS, VIEWS

    parser.add_argument("--scenes", nargs="+", default=list(BENCH_SCENES),
                        help=f"scene names, YAML files or family:seed (a generated scene, e.g. crossing:1001; "
                             f"default: {' '.join(BENCH_SCENES)})")
    parser.add_argument("--planners", nargs="+", default=list(DEFAULT_PLANNERS),
                        help=f"planner configurations (default: {' '.join(DEFAULT_PLANNERS)})")
    parser.add_argument("--time", type=argtypes.positive, default=10.0, help="time per run [s] (default 10)")
    parser.add_argument("--runs", type=argtypes.positive_int, default=20, help="runs (seeds) per planner (default 20)")
    parser.add_argument("--iterations", type=argtypes.positive_int, default=None, metavar="N",
                        help="LQR-RRT*'s runs end after N planner iterations (the same tree on any load); the "
                             "stock planners keep the --time limit (OMPL's Benchmark sets their termination)")
    parser.add_argument("--workers", type=argtypes.positive_int, default=None, metavar="N",
                        help="spread the runs over N Ray workers (a local Ray instance; default: every run in "
                             "this process, one fork per run)")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="spread the runs over this Ray cluster's workers (e.g. auto, or ray://head:10001)")
    parser.add_argument("--views", nargs="+", default=list(DEFAULT_VIEWS), choices=VIEWS,
                        help="how moving keep-outs are given to the planners: motion (as they are; frozen at "
                             "t = 0 for a time-unaware problem), frozen (at t = 0, for every planner), swept "
                             "(their sweep as static keep-outs); default: motion swept")
    parser.add_argument("--out", default="runs/bench", help="output directory (default runs/bench)")
    parser.add_argument("--smoother", default="shortcut", choices=("shortcut", "ompl", "lqr", "none"),
                        help="post-processing smoother applied to every planner's path")
    parser.add_argument("--reference", default="path", choices=("path", "trajectory"),
                        help="re-time the smoothed path (default) or follow the planner's own timed "
                             "trajectory where it has one (LQR-RRT*, control planners)")
    parser.add_argument("--refine", action="store_true",
                        help="then LQ-refine every planner's kept flight among the keep-outs and fly the "
                             "refinement where it is free and cheaper (planning/refine.py)")


def _cell(row: dict, key: str, fmt: str = "{:.3g}") -> str:
    v = row.get(key)
    return fmt.format(v) if v is not None else "-"


def format_table(results: dict, seconds: dict | None = None) -> str:
    lines = []
    for scene, table in results.items():
        took = f" ({seconds[scene]:.0f} s)" if seconds and scene in seconds else ""
        lines.append(f"{scene}{took}:")
        lines.append(f"  {'planner':24s} {'exact':>6s} {'flown':>6s} {'collide':>7s} {'t_first[s]':>10s} "
                     f"{'LQR cost':>9s} {'/stock':>6s} {'effort':>8s} {'settle[s]':>9s} {'clear[m]':>8s}")
        for name, row in table.items():
            lines.append(f"  {name:24s} {row['success_rate']:6.2f} {row['flown_success_rate']:6.2f} "
                         f"{row['flown_collisions']:7d} {_cell(row, 'median_first_solution_times'):>10s} "
                         f"{_cell(row, 'median_lqr_cost'):>9s} {_cell(row, 'cost_to_best_stock', '{:.3f}'):>6s} "
                         f"{_cell(row, 'median_control_effort'):>8s} {_cell(row, 'median_settling_time'):>9s} "
                         f"{_cell(row, 'median_flown_min_clearance', '{:.3f}'):>8s}")
    return "\n".join(lines)


MARKDOWN_COLUMNS = ("planner", "exact", "flown success", "flown collisions", "t_first median [s]",
                    "flown LQR cost median", "/ best stock", "effort [N^2 s]", "settling [s]", "flown min clearance [m]")


def format_markdown(results: dict, seconds: dict | None = None) -> str:
    """The tables as Markdown (written to summary.md: what docs/benchmarks.md quotes)."""
    out = []
    for scene, table in results.items():
        took = f" ({seconds[scene]:.0f} s)" if seconds and scene in seconds else ""
        out += [f"**{scene}**{took}", "", "| " + " | ".join(MARKDOWN_COLUMNS) + " |",
                "|" + "---|" * len(MARKDOWN_COLUMNS)]
        for name, row in table.items():
            n = row["runs"]
            cells = [name, f"{row['exact']}/{n}", f"{row['flown_success']}/{n}", str(row["flown_collisions"]),
                     _cell(row, "median_first_solution_times"), _cell(row, "median_lqr_cost", "{:.2f}"),
                     _cell(row, "cost_to_best_stock", "{:.3f}"), _cell(row, "median_control_effort", "{:.2f}"),
                     _cell(row, "median_settling_time", "{:.1f}"), _cell(row, "median_flown_min_clearance", "{:.3f}")]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def run(args) -> int:
    import json

    from ..bench.planners import run_benchmark
    from ..bench.tasks import make_executor
    from ..output_dir import check_output_dir
    from ..bench.scenes import load_scene
    from ..planning import registry

    check_output_dir(args.out)
    for name in args.planners:      # every named file read (and checked) before the first run
        registry.load_config(name)
    for scene in args.scenes:
        load_scene(scene)
    executor = make_executor(args.workers, args.address)
    results = run_benchmark(args.scenes, args.planners, args.time, args.runs, Path(args.out), args.seed,
                            args.smoother, views=args.views, reference=args.reference, iterations=args.iterations,
                            refine=args.refine, executor=executor)
    seconds = json.loads((Path(args.out) / "summary.json").read_text()).get("seconds")
    (Path(args.out) / "summary.md").write_text(format_markdown(results, seconds))
    print(format_table(results, seconds))
    print(f"-> {args.out}/ (benchmark.db, logs, plots, summary.json)")
    return 0
