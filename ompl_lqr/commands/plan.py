"""Plan one leg of a scene, smooth it by shortcutting, re-time it with LQR, write everything.

Writes into --out (each file atomically, each as soon as its step finishes, so a failure later on
keeps what was done): path.npz (kind planned), smoothed.npz (kind smoothed), retimed.npz (kind
retimed), fig5_path_vs_smoothed.png, fig6_retimed_vs_smoothed.png and summary.json (planning time,
tree size, cost, smoothing gain, settling time, min clearance; rewritten after every step, with
"steps_done" and, on failure, "error").
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..atomic import write_json
from ..errors import InputError, OmplLqrError, PlanningError
from ..output_dir import check_output_dir
from . import argtypes

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("--scene", required=True, help="scene YAML file or shipped scene name (printer_to_site, ...)")
    parser.add_argument("--planner", default="lqr_rrtstar", help="planner configuration name (planners/*.yaml)")
    parser.add_argument("--time", type=argtypes.positive, default=5.0, help="planning time [s] (default 5)")
    parser.add_argument("--out", default=None, help="output directory (default runs/plan_<scene>_<planner>)")
    parser.add_argument("--smoother", default="shortcut", choices=("shortcut", "ompl", "lqr", "none"),
                        help="shortcut: seeded straight-line shortcuts (reproducible, default); ompl: PathSimplifier.simplifyMax; lqr: LQR-steer shortcuts")
    parser.add_argument("--accept-approximate", action="store_true",
                        help="go on with a path that ends short of the goal (marked approximate in every file); "
                             "without it an approximate result is an error")


def planner_overrides(name: str, seed: int) -> dict:
    """Our Python planner takes the numpy seed; OMPL's planners use OMPL's (seeded by the CLI)."""
    from ..planning import registry

    return {"seed": int(seed)} if registry.load_config(name).is_ours else {}


def path_trajectory(problem, result):
    """The planner's output as a Trajectory (LQR-RRT*: its dense LQR trajectory; others: the
    untimed path), full states either way (:func:`~ompl_lqr.trajectory.untimed_path`)."""
    from ..trajectory import untimed_path

    if result.trajectory is not None:
        return result.trajectory
    space = problem.space
    return untimed_path(result.states, space.state_map, "planned", {"planner": result.planner},
                        getattr(space.system, "layout", None))


def run_plan(scene_spec: str, planner: str, plan_time: float, out: Path, seed: int, smoother: str = "shortcut",
             accept_approximate: bool = False) -> dict:
    """The whole pipeline (module doc); returns the summary. An approximate planning result (a path
    ending short of the goal) is a PlanningError giving the distance left, unless ``accept_approximate``."""
    from ..planning import registry
    from ..planning.postprocess import PostprocessOptions, postprocess
    from ..planning.problem import PlanningProblem
    from ..scene.scene import Scene
    from ..trajectory import untimed_path

    out = check_output_dir(out)
    scene = Scene.load(scene_spec)
    _check_query(scene)
    registry.load_config(planner)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"scene": scene.name, "planner": planner, "time_budget": plan_time, "seed": seed,
                     "smoother": smoother, "steps_done": []}

    def done(step: str) -> None:
        summary["steps_done"].append(step)
        write_json(out / "summary.json", summary)

    try:
        problem = PlanningProblem.from_scene(scene)
        result = problem.solve(planner, time=plan_time, **planner_overrides(planner, seed))
        summary.update(status=result.status, exact=result.exact, planning_time=result.planning_time,
                       tree_size=result.tree_size, path_cost=result.cost, path_states=0,
                       first_solution_time=result.progress.get("first_solution_time"))
        if not result.solved:
            raise PlanningError(f"{planner} found no path in {plan_time:g} s ({result.status})")
        summary["path_states"] = int(len(result.states))
        if not result.exact:
            left = goal_distance(problem, result.states[-1])
            summary["goal_distance_m"] = left
            if not accept_approximate:
                raise PlanningError(f"{planner} found only an approximate path in {plan_time:g} s: it ends "
                                    f"{left:.3f} m from the goal of scene {scene.name} (goal walled in? more --time? "
                                    f"--accept-approximate keeps it)")
            log.warning("approximate path kept (--accept-approximate): it ends %.3f m from the goal", left)
        approximate = {"approximate": True, "goal_distance_m": summary["goal_distance_m"]} if not result.exact else {}
        planned = path_trajectory(problem, result)
        planned.meta.update(approximate)
        planned.save(out / "path.npz")
        done("plan")

        processed = postprocess(problem, result.states, rng=np.random.default_rng(seed),
                                options=PostprocessOptions(smoother=smoother), trajectory=result.trajectory)
        sm, rt = processed.smoothing, processed.retiming
        untimed_path(sm.path, problem.space.state_map, "smoothed", {"method": sm.method, **approximate},
                     getattr(problem.space.system, "layout", None)).save(out / "smoothed.npz")
        summary.update(smoothing=sm.summary(), smoothing_length_gain=sm.length_gain, smoothing_cost_gain=sm.cost_gain)
        done("smooth")

        rt.trajectory.meta.update(scene=scene.name, planner=planner, **approximate)
        rt.trajectory.save(out / "retimed.npz")
        summary.update({k: v for k, v in processed.summary().items() if k != "smoothing"})
        summary["min_clearance"] = rt.min_clearance
        done("retime")

        from ..viz.planning_plots import plot_path_vs_smoothed, plot_retimed_vs_smoothed

        space = problem.space
        plot_path_vs_smoothed(result.states, sm.path, out / "fig5_path_vs_smoothed.png",
                              title=f"{scene.name}: {planner} path vs shortcut-smoothed")
        plot_retimed_vs_smoothed(rt.trajectory.t, space.project(rt.trajectory.x), rt.waypoint_times,
                                 space.project(rt.waypoints), rt.settling_time, out / "fig6_retimed_vs_smoothed.png",
                                 title=f"{scene.name}: LQR re-timed vs smoothed reference")
        done("plot")
    except OmplLqrError as exc:
        summary["error"] = str(exc)
        write_json(out / "summary.json", summary)
        raise
    return summary


def goal_distance(problem, state) -> float:
    """Position distance [m] from a planned state (planned coordinates) to the problem's goal."""
    idx = list(problem.checker.position_indices)
    return float(np.linalg.norm(np.asarray(state, dtype=float)[idx] - problem.goal[idx]))


def _check_query(scene) -> None:
    """A start that already satisfies the goal leaves nothing to plan: say so before planning."""
    gap = float(np.linalg.norm(np.subtract(scene.goal.position, scene.start.position)))
    tolerance = scene.goal.tolerance or 0.05
    if gap <= tolerance and scene.goal.attitude == scene.start.attitude:
        raise InputError("goal.position", list(scene.goal.position), f"the goal is {gap:.3g} m from the start, "
                                                                      f"within its tolerance {tolerance:g} m: nothing to plan")


def run(args) -> int:
    out = Path(args.out) if args.out else Path("runs") / f"plan_{Path(args.scene).stem}_{Path(args.planner).stem}"
    t0 = time.perf_counter()
    s = run_plan(args.scene, args.planner, args.time, out, args.seed, args.smoother, args.accept_approximate)
    short_of_goal = f" (ends {s['goal_distance_m']:.3f} m from the goal)" if "goal_distance_m" in s else ""
    print(f"{s['scene']}: {s['planner']} {s['status']}{short_of_goal} in {s['planning_time']:.2f} s, tree {s['tree_size']}, "
          f"cost {s['path_cost']:.4g}; smoothing length gain {100 * s['smoothing_length_gain']:.1f} %; "
          f"re-timed settling time {s['settling_time']:.2f} s, min clearance {s['min_clearance']:.3f} m, "
          f"LQR cost {s['lqr_cost']:.4g}, effort {s['control_effort']:.4g}  ->  {out}/ "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0
