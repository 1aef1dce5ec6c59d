"""Run a sweep: every run of SPEC (a sweep spec file or shipped name, docs/sweeps.md), one
closed-loop mission (or planning problem) each, on a local Ray instance sized to this machine
(default), on a Ray cluster (--address), or in this process (--serial). Every finished run is
written at once to DIR/results.parquet (a killed sweep keeps what it had; --resume skips the runs
that are done); DIR/report.md has the success rates, clearances, solve times and the figures.
Run seeds come from the spec's seed and each run's index (the common --seed is not used)."""
from __future__ import annotations

from pathlib import Path

from .argtypes import positive_int


def add_arguments(parser) -> None:
    parser.add_argument("spec", metavar="SPEC", help="sweep spec YAML file or shipped name (data/sweeps/)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweeps/<spec name>)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="run in this process, without Ray (debugging, reference)")
    where.add_argument("--address", default=None, metavar="ADDR",
                       help="join this Ray cluster (e.g. auto, or ray://head:10001) instead of starting one")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="Ray workers (default: one per CPU of the machine or cluster)")
    parser.add_argument("--resume", action="store_true", help="continue the sweep in --out: skip runs that are done")
    parser.add_argument("--keep-runs", action="store_true", help="keep every run's mission files under DIR/runs/")
    parser.add_argument("--dry-run", action="store_true", help="validate the spec and list the runs, run nothing")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..output_dir import check_output_dir
    from ..sweep import SweepSpec, plan, run_sweep

    spec = SweepSpec.load(args.spec)
    design = plan(spec)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / spec.name
    if args.dry_run:
        print(f"sweep {spec.name}: {len(design)} {spec.kind} runs on {spec.base} "
              f"({spec.cells} grid cells x {spec.sample.count if spec.sample else 1} draws x {spec.repeat} repeats)")
        for run in list(design.runs())[:20]:
            print(f"  {run.name} seed {run.seed} {run.values}")
        if len(design) > 20:
            print(f"  ... {len(design) - 20} more")
        return 0
    check_output_dir(out)
    quiet = getattr(args, "quiet", False)
    outcome = run_sweep(spec, out, serial=args.serial, workers=args.workers, address=args.address,
                        resume=args.resume, progress=not (quiet or args.no_progress), keep_runs=args.keep_runs,
                        quiet_workers=getattr(args, "verbose", 0) < 2, design=design)
    c = outcome.counts
    if not quiet:
        print(f"sweep {spec.name}: {outcome.ran} runs in {outcome.wall_time_s:.1f} s on {outcome.workers} "
              f"{outcome.executor} worker(s) ({outcome.skipped} done before); {sum(c.values())} rows: "
              f"{c['ok']} ok, {c['failed']} failed, {c['timeout']} timeout, {c['error']} error; "
              f"success {100 * outcome.success_rate:.1f} %")
        print(f"  table: {out / 'results.parquet'}" + (f", report: {outcome.report}" if outcome.report else ""))
    return 1 if c["error"] or c["timeout"] else 0
