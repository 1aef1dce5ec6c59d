"""How cheap can any flight of a scene be? LQ refinement (docs/smoothing.md "LQ refinement") started
from many routes, not only the ones the planners found: the straight line and start -> via -> goal
for every via point of a grid over the workspace. Each refined reference is flown from the true
start and checked like every benchmark flight (postprocess.fly_refined); the table gives the
cheapest flown cost over all starts, and with ``--db`` (an `ompl-lqr bench` database) its ratio to
the best stock planner's median flown cost there (any view of the scene).

    python bench/route_optimum.py                        # the issue-9 target scenes, 5 x 5 x 3 via points
    python bench/route_optimum.py moving_start --grid 3 3 2 --db runs/bench/benchmark.db

A multi-start local search, not a proof of optimality: a route no start leads to is not tried.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from ompl_lqr.bench.scenes import load_scene, planning_problem
from ompl_lqr.planning.postprocess import PostprocessOptions, configuration_channels, fly_refined, make_tracker
from ompl_lqr.planning.refine import RefineOptions
from ompl_lqr.trajectory import Trajectory

SCENES = ("moving_start", "crossing", "drifting_part", "printer_to_site")
SPEED = 0.15   # m/s: the warm route's pace (the horizon is its duration + RefineOptions.extra_time)


def warm_flight(problem, via) -> Trajectory:
    """A timed straight route start -> via -> goal (via None: start -> goal); only its positions
    matter to the refinement."""
    space = problem.space
    points = [problem.start[:3]] + ([np.asarray(via, float)] if via is not None else []) + [problem.goal[:3]]
    legs = np.linalg.norm(np.diff(points, axis=0), axis=1)
    knots = np.concatenate([[0.0], np.cumsum(legs)]) / SPEED
    t = np.linspace(0.0, max(knots[-1], 1.0), 200)
    x = np.repeat(problem.goal[None, :], t.size, axis=0)
    for i in range(3):
        x[:, i] = np.interp(t, knots, [p[i] for p in points])
    return Trajectory(problem.start_time + t, space.embed(x), np.zeros((t.size, space.system.nu)))


def via_points(problem, grid) -> list:
    low, high = problem.space.low[:3], problem.space.high[:3]
    axes = [np.linspace(lo + 0.1, hi - 0.1, n) for lo, hi, n in zip(low, high, grid)]
    return [None] + [np.array(p) for p in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)]


def optimum(name: str, grid, options: RefineOptions) -> dict:
    problem = planning_problem(load_scene(name), "motion")
    post = PostprocessOptions()
    tracker = make_tracker(problem.space, post)
    ropts = replace(post.retiming, channels=configuration_channels(problem.space.system))
    costs, t0 = [], time.perf_counter()
    for via in via_points(problem, grid):
        _, cost = fly_refined(problem, warm_flight(problem, via), tracker, ropts, options, problem.full_start)
        costs.append((cost, via))
    free = sorted(((c, v) for c, v in costs if np.isfinite(c)), key=lambda cv: cv[0])
    return {"scene": name, "starts": len(costs), "free": len(free), "best": free[0] if free else (np.inf, None),
            "optima": _distinct([c for c, _ in free]), "seconds": time.perf_counter() - t0}


def _distinct(costs, rel: float = 0.01) -> list:
    """The sorted costs, one per 1 % cluster (the local optima the starts reached)."""
    out = []
    for c in costs:
        if not out or c > out[-1] * (1 + rel):
            out.append(c)
    return out


def best_stock(db: str) -> dict:
    """{scene: the lowest median flown LQR cost of a stock planner over its flown successes in one
    view of the scene (the bench table's ``/ best stock``)}."""
    from refined_cost import rows       # bench/refined_cost.py: the runs of a benchmark.db

    best: dict = {}
    for view, planners in rows(db).items():
        for planner, runs in planners.items():
            costs = [cost for ok, _, cost in runs if ok]
            if costs and "lqr_rrtstar" not in planner:
                scene = view.split("+")[0]
                best[scene] = min(best.get(scene, np.inf), float(np.median(costs)))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--grid", nargs=3, type=int, default=[5, 5, 3], metavar=("NX", "NY", "NZ"))
    ap.add_argument("--iterations", type=int, default=20, help="convex steps per start (RefineOptions)")
    ap.add_argument("--extra-time", type=float, default=RefineOptions.extra_time,
                    help="horizon past the warm route's duration [s] (RefineOptions.extra_time)")
    ap.add_argument("--db", help="an ompl-lqr bench benchmark.db: compare with its best stock planner")
    args = ap.parse_args()
    options = RefineOptions(iterations=args.iterations, extra_time=args.extra_time)
    stock = best_stock(args.db) if args.db else {}
    print("| scene | starts | flown free | cheapest flown cost | its via point | distinct optima (1 %) | "
          "best stock (median flown) | cheapest / best stock | seconds |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        r = optimum(name, args.grid, options)
        cost, via = r["best"]
        ref = stock.get(name)
        via_text = "direct" if via is None else "[" + ", ".join(f"{v:.2f}" for v in via) + "]"
        optima = ", ".join(f"{c:.2f}" for c in r["optima"][:6]) + (" ..." if len(r["optima"]) > 6 else "")
        print(f"| {name} | {r['starts']} | {r['free']} | {cost:.2f} | {via_text} | {optima} | "
              f"{'-' if ref is None else f'{ref:.2f}'} | {'-' if ref is None else f'{cost / ref:.3f}'} | "
              f"{r['seconds']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
