"""Time-aware planning: LQR-RRT* against og.RRTstar on the scenes where timing matters, every plan
post-processed the same way (ompl_lqr.planning.postprocess: the flight is checked at the times it is
flown; a flight that collides, on the way or while holding at the goal, is a failure).

    python bench/time_aware.py 10 10            # 10 seeds, 10 s per plan, all scenes and planners
    python bench/time_aware.py 3 5 crossing     # 3 seeds, 5 s, one scene

Scenes: ``crossing``, ``drifting_part`` (moving keep-outs) and ``moving_start`` (printer_to_site from
a start moving at 0.12 m/s towards the pyramid). LQR-RRT* hands post-processing its timed trajectory;
the stock planners' paths have no times. One table row per scene and planner: success (exact and
flown collision-free), flown LQR cost (median over successes), first-solution time (LQR-RRT*), the
post-processing route counts, and the ratio of LQR-RRT*'s median cost to og.RRTstar's.
"""
from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np
from ompl import util as ou

from ompl_lqr.planning.postprocess import postprocess
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene

ou.setLogLevel(ou.LOG_NONE)
SCENES = ("crossing", "drifting_part", "moving_start")
PLANNERS = ("lqr_rrtstar", "rrtstar")


def problem(name: str) -> PlanningProblem:
    if name == "moving_start":
        scene = Scene.load("printer_to_site")
        start = scene.start.base_state()
        start[6] = 0.12                                   # m/s towards the pyramid
        return PlanningProblem.from_scene(scene, start=start)
    return PlanningProblem.from_scene(Scene.load(name))


def run(scene: str, planner: str, seeds: int, budget: float) -> dict:
    pr = problem(scene)
    costs, firsts, routes, ok = [], [], Counter(), 0
    for seed in range(seeds):
        kw = {"seed": seed} if planner == "lqr_rrtstar" else {}
        r = pr.solve(planner, time=budget, **kw)
        if not r.exact:
            routes["unsolved"] += 1
            print(f"  {scene} {planner} seed {seed}: no exact solution", flush=True)
            continue
        if r.progress.get("first_solution_time") is not None:
            firsts.append(r.progress["first_solution_time"])
        clock = time.perf_counter()
        s = postprocess(pr, r.states, rng=np.random.default_rng(seed), trajectory=r.trajectory).summary()
        routes[s["route"] if s["flown_status"] == "reached" else s["flown_status"]] += 1
        if s["flown_status"] == "reached":
            ok += 1
            costs.append(s["lqr_cost"])
        print(f"  {scene} {planner} seed {seed}: {s['flown_status']} via {s['route']} (tried {s['routes_tried']}) "
              f"cost {s['lqr_cost']:.2f} clearance {s['min_clearance']:.3f} holds {s['holds_at_goal']} "
              f"duration {s['retimed_duration']:.1f} s post {time.perf_counter() - clock:.1f} s", flush=True)
    return {"ok": ok, "n": seeds, "cost": float(np.median(costs)) if costs else float("inf"),
            "first": float(np.median(firsts)) if firsts else None, "routes": dict(routes), "costs": costs}


def main(argv: list[str]) -> None:
    seeds = int(argv[0]) if argv else 10
    budget = float(argv[1]) if len(argv) > 1 else 10.0
    scenes = argv[2:] or list(SCENES)
    rows = []
    for scene in scenes:
        res = {p: run(scene, p, seeds, budget) for p in PLANNERS}
        ours, stock = res["lqr_rrtstar"]["cost"], res["rrtstar"]["cost"]
        ratio = ours / stock if np.isfinite(stock) and np.isfinite(ours) else None
        for p in PLANNERS:
            r = res[p]
            first = f"{r['first']:.2f}" if r["first"] is not None else "-"
            rows.append(f"| {scene} | {p} | {r['ok']}/{r['n']} | {r['cost']:.2f} | {first} | "
                        f"{', '.join(f'{k} {v}' for k, v in sorted(r['routes'].items()))} | "
                        f"{'' if p == 'rrtstar' else ('-' if ratio is None else f'{ratio:.3f}')} |")
    print(f"\nseeds {seeds}, {budget:g} s per plan")
    print("| scene | planner | flown collision-free | flown LQR cost (median) | first solution [s] (median) | routes | ours / og.RRTstar |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main(sys.argv[1:])
