"""Success benchmark in narrow spaces: first exact solutions per scene, planner and seed.

    python bench/planner_success.py                                # the shipped scenes + unseen family seeds, 20 seeds, 10 s
    python bench/planner_success.py --scenes narrow_passage,gates:1001 --planners lqr_rrtstar_guided,rrtstar --seeds 5
    python bench/planner_success.py --iterations 3000              # an iteration budget instead of a wall-clock cap
    python bench/planner_success.py --out table.md                 # the table also to a file

Scenes: shipped names or family:seed (window_walls, gates, clutter, bent_tunnel; ompl_lqr/scene/families.py).
The family seeds below (1001, 1002) were never used to tune the planner (tuning used seeds 0-2 and the
shipped scenes). Prints one line per run, then the markdown table (ompl_lqr/bench/success.py) with
the command, date and load average.
"""
import argparse
import datetime
import os
import sys

from ompl import util as ou

from ompl_lqr.bench.success import benchmark, markdown
from ompl_lqr.seeding import seed_everything

SHIPPED = ["printer_to_site", "site_to_printer", "narrow_passage", "cluttered", "slalom", "bent_tunnel"]
UNSEEN = [f"{family}:{seed}" for family in ("window_walls", "gates", "clutter", "bent_tunnel") for seed in (1001, 1002)]
PLANNERS = ["lqr_rrtstar_guided", "lqr_rrtstar", "rrtstar", "rrtconnect"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(SHIPPED + UNSEEN))
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 (our planner's seed; stock: run index)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--time", type=float, default=10.0, help="wall-clock cap per run [s]")
    ap.add_argument("--iterations", type=int, default=None, help="iteration budget per run instead of --time")
    ap.add_argument("--out", default=None, help="also write the table to this file")
    args = ap.parse_args(argv)
    ou.setLogLevel(ou.LOG_NONE)
    seed_everything(1)
    load0 = os.getloadavg()
    started = datetime.datetime.now().isoformat(timespec="minutes")
    seeds = range(args.first_seed, args.first_seed + args.seeds)

    def report(run):
        print(f"{run.scene} {run.planner} seed {run.seed}: exact={run.exact} time={run.time:.3f} "
              f"iterations={'-' if run.iterations is None else run.iterations} nodes={run.nodes}", flush=True)

    rows = benchmark(args.scenes.split(","), args.planners.split(","), seeds, args.time, args.iterations, report)
    budget = f"{args.iterations} iterations" if args.iterations else f"{args.time:g} s"
    load1 = os.getloadavg()
    head = (f"`python bench/planner_success.py {' '.join(argv if argv is not None else sys.argv[1:])}`, started "
            f"{started}, load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end\n\n")
    table = head + markdown(rows, budget)
    print("\n" + table)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
