"""The on-orbit assembly mission of the paper ("Simulation Results", Figs. 5-8): Astrobee fetches
parts from a 3D printer and builds a pyramid, leg by leg (LQR-RRT*, shortcut smoothing, LQR
re-timing, MPC tracking). Writes per-leg trajectories, a summary table, figures, a 3D replay
(replay.html, opens offline) and report.md to --out. Without arguments it runs the shipped
10-part scenario data/scenes/pyramid_assembly.yaml."""
from __future__ import annotations

import sys
import time

from ..output_dir import check_output_dir
from . import argtypes


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", default=None, metavar="FILE",
                        help="scenario YAML file or shipped name (default: pyramid_assembly)")
    parser.add_argument("--parts", type=argtypes.positive_int, default=None, metavar="N",
                        help="build only the first N parts")
    parser.add_argument("--planner", default=None, metavar="NAME", help="named planner (planners/*.yaml)")
    parser.add_argument("--controller", default=None, metavar="NAME",
                        help="controller: nmpc | ltv-mpc | lqr (or any registered name)")
    parser.add_argument("--time-per-leg", type=argtypes.positive, default=None, metavar="S",
                        help="planning budget per leg [s]")
    parser.add_argument("--out", default="out/assemble", metavar="DIR", help="output folder (default out/assemble)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..mission.assembly import AssemblyMission
    from ..mission.report import write_outputs
    from ..mission.scenario import Scenario

    out = check_output_dir(args.out)
    scenario = Scenario.load(args.scenario).with_overrides(
        parts=args.parts, planner=args.planner, controller=args.controller, time_per_leg=args.time_per_leg)
    quiet = getattr(args, "quiet", False)
    start = time.perf_counter()
    mission = AssemblyMission(scenario, out, seed=args.seed, progress=not (quiet or args.no_progress))
    result = mission.run()
    outputs = write_outputs(result, mission.robot, out)
    wall = time.perf_counter() - start
    for leg in result.legs:
        if leg.status == "failed":
            print(f"leg {leg.name} failed: {leg.reason}", file=sys.stderr)
    if not quiet:
        worst = _worst(result.legs, "min_clearance_m")
        errors = [leg.placement_error_m for leg in result.legs if leg.placement_error_m is not None]
        print(f"assembly {scenario.name}: {result.status}, {result.parts_placed}/{len(result.tasks)} parts placed, "
              f"{len(result.legs)} legs, mission {result.timeline.end_time:.1f} s simulated, wall {wall:.1f} s")
        if worst is not None:
            bodies = ", ".join(f"{name} {value:.3f}" for name, value in
                               (("base", _worst(result.legs, "base_m")), ("arm", _worst(result.legs, "arm_m")),
                                ("carried part", _worst(result.legs, "part_m"))) if value is not None)
            print(f"  min clearance {worst:.3f} m ({bodies}); max placement error "
                  f"{max(errors) if errors else float('nan'):.4f} m (tolerance {scenario.checks.placement_tolerance:g} m)")
        print(f"  report: {out / outputs['report']}" + (f", replay: {out / outputs['replay']}" if outputs["replay"] else ""))
    return 0 if result.status == "complete" else 1


def _worst(legs, key: str):
    """The smallest ``clearance[key]`` over the legs (None when no leg has it)."""
    values = [leg.clearance.get(key) for leg in legs if leg.clearance.get(key) is not None]
    return min(values, default=None)
