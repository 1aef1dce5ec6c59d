"""LQR-RRT* speed on printer_to_site (Astrobee base, 12 planned states; ``--scene NAME`` another
shipped scene, ``--scene family:seed`` a generated one, scene/families.py).

    python bench/planner_speed.py iter 1000 3000 10000   # ms/iteration at those tree sizes
    python bench/planner_speed.py iter 1000 10000 --scene clutter:101
    python bench/planner_speed.py first 20 10            # first-solution time over 20 seeds, 10 s cap
    python bench/planner_speed.py cost 10 10             # re-timed LQR cost after 10 s: ours vs og.RRTstar (2 objectives)
"""
import sys
import time

import numpy as np
from ompl import util as ou

from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.bench.scenes import load_scene

ou.setLogLevel(ou.LOG_NONE)


SCENE = "printer_to_site"


def problem():
    return PlanningProblem.from_scene(load_scene(SCENE))     # a shipped name, a YAML file or family:seed


def iteration_times(sizes, repeats=200):
    pr = problem()
    p = pr.make_planner("lqr_rrtstar", seed=0)
    pr.ss.setPlanner(p)
    pr.ss.solve(0.01)
    out = {}
    for n in sorted(sizes):
        while p.n < n:
            p.iterate()
        t0, c0, i0 = time.perf_counter(), time.process_time(), p.iterations
        blocks = []    # 5 blocks of repeats/5: their median shrugs off a pre-emption by another process
        for _ in range(5):
            b0 = time.perf_counter()
            for _ in range(repeats // 5):
                p.iterate()
            blocks.append((time.perf_counter() - b0) / (repeats // 5) * 1e3)
        out[n] = (time.perf_counter() - t0) / (p.iterations - i0) * 1e3
        cpu = (time.process_time() - c0) / (p.iterations - i0) * 1e3   # this process only: less load-dependent
        print(f"nodes {n}: {out[n]:.2f} ms/iteration (cpu {cpu:.2f} ms; median of 5 blocks {np.median(blocks):.2f} ms)",
              flush=True)
    return out


def first_solutions(seeds, cap):
    pr = problem()
    times = []
    for seed in range(seeds):
        r = pr.solve("lqr_rrtstar", time=cap, seed=seed, stop_on_first=True)
        t = r.progress["first_solution_time"] if r.exact else None
        times.append(t)
        print(f"seed {seed}: exact={r.exact} first={t} nodes={r.tree_size}", flush=True)
    ok = [t for t in times if t is not None]
    print(f"first solution: median {np.median(ok):.3f} s, max {max(ok):.3f} s, success {len(ok)}/{seeds} within {cap} s")


def costs(seeds, budget):
    """path_cost of the returned states and the re-timed LQR cost per planner: every path through the
    same post-processing (postprocess.postprocess: seeded shortcuts + LQR re-timing of the vertices);
    for LQR-RRT* also its own trajectory followed (reference="trajectory"). Ratios to og.RRTstar."""
    from ompl_lqr.planning.postprocess import PostprocessOptions, postprocess

    pr = problem()
    medians = {}
    for name in ("lqr_rrtstar", "rrtstar", "rrtstar_lqr"):
        vals, retimed, followed, secs = [], [], [], []
        for seed in range(seeds):
            kw = {"seed": seed} if name == "lqr_rrtstar" else {}
            r = pr.solve(name, time=budget, **kw)
            vals.append(r.cost if r.exact else np.inf)
            if not r.exact:
                retimed.append(np.inf)
                continue
            t0 = time.perf_counter()
            post = postprocess(pr, r.states, rng=np.random.default_rng(seed), options=PostprocessOptions())
            secs.append(time.perf_counter() - t0)
            retimed.append(post.summary()["lqr_cost"])
            if r.trajectory is not None:
                own = postprocess(pr, r.states, rng=np.random.default_rng(seed), trajectory=r.trajectory,
                                  options=PostprocessOptions(reference="trajectory"))
                followed.append(own.summary()["lqr_cost"])
        medians[name] = float(np.median(retimed))
        extra = f"; own trajectory followed: median {np.median(followed):.2f}" if followed else ""
        print(f"{name}: after {budget} s over {seeds} runs: path_cost median {np.median(vals):.2f}; re-timed LQR "
              f"cost median {medians[name]:.2f} ({', '.join(f'{v:.2f}' for v in retimed)}); post-processing "
              f"max {max(secs, default=0):.2f} s{extra}", flush=True)
    print(f"ratio lqr_rrtstar / rrtstar (re-timed, medians): {medians['lqr_rrtstar'] / medians['rrtstar']:.3f}; "
          f"/ rrtstar_lqr: {medians['lqr_rrtstar'] / medians['rrtstar_lqr']:.3f}")


if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--scene" in argv:
        at = argv.index("--scene")
        SCENE = argv[at + 1]
        del argv[at:at + 2]
    what, args = argv[0], [float(a) for a in argv[1:]]
    if what == "iter":
        iteration_times([int(a) for a in args] or [1000, 3000, 10000])
    elif what == "first":
        first_solutions(int(args[0]) if args else 20, args[1] if len(args) > 1 else 10.0)
    elif what == "cost":
        costs(int(args[0]) if args else 3, args[1] if len(args) > 1 else 10.0)
    else:
        raise SystemExit(__doc__)
