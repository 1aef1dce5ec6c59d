"""The on-orbit assembly mission of the paper ("Simulation Results", Figs. 5-8): Astrobee fetches
parts from a 3D printer and builds a pyramid, leg by leg (LQR-RRT*, shortcut smoothing, LQR
re-timing, MPC tracking). Writes per-leg trajectories, a summary table, figures, a 3D replay
(replay.html, opens offline) and report.md to --out. Without arguments it runs the shipped
10-part scenario data/scenes/pyramid_assembly.yaml."""
from __future__ import annotations

import sys
import time
from pathlib import Path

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
    parser.add_argument("--iterations-per-leg", type=argtypes.positive_int, default=None, metavar="N",
                        help="planning budget per leg in planner iterations (reproducible on any load; default: "
                             "the scenario's, 500)")
    parser.add_argument("--time-per-leg", type=argtypes.positive, default=None, metavar="S",
                        help="wall-clock planning cap per leg [s]; given alone, the wall clock is the budget "
                             "(not reproducible under load)")
    parser.add_argument("--delay", default=None, metavar="MODEL",
                        help="computation delay of the controller: step (one control step late, the default: "
                             "reproducible), measured, none, or a fixed latency in seconds")
    parser.add_argument("--out", default="out/assemble", metavar="DIR", help="output folder (default out/assemble)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the stopped run in --out after its last finished leg (default: start clean)")
    parser.add_argument("--status", action="store_true",
                        help="only say whether the run in --out is running, finished or stopped, and exit")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..mission import runstate
    from ..mission.assembly import AssemblyMission
    from ..mission.scenario import Scenario

    if args.status:
        out = Path(args.out)
        print(runstate.describe(out))
        doc = runstate.read_summary(out)
        return 0 if doc is not None and doc["effective_status"] == "complete" else 1
    out = check_output_dir(args.out)
    scenario = Scenario.load(args.scenario).with_overrides(
        parts=args.parts, planner=args.planner, controller=args.controller, time_per_leg=args.time_per_leg,
        iterations_per_leg=args.iterations_per_leg, delay=args.delay)
    quiet = getattr(args, "quiet", False)
    start = time.perf_counter()
    mission = AssemblyMission(scenario, out, seed=args.seed, progress=not (quiet or args.no_progress))
    result = mission.run(resume=args.resume, report=True)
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
        rt = result.realtime()
        print(f"  deadline misses {rt['misses']} ({rt['cpu_misses']} by CPU time; deadline {rt['deadline_ms']} ms, "
              f"delay {rt['delay']}; computation "
              f"p99 {_ms(rt['compute_ms']['p99'])}, max {_ms(rt['compute_ms']['max'])}); "
              f"reproducible: {'yes' if result.reproducible()['all'] else 'no'}"
              + (f"; resumed after {result.resumed_legs} legs" if result.resumed_legs else ""))
        if result.report:
            replay = out / "replay.html"
            print(f"  report: {out / result.report}" + (f", replay: {replay}" if replay.is_file() else ""))
    if result.status != "complete":
        print(f"assembly {scenario.name}: {result.status}: {result.reason}", file=sys.stderr)
    return 0 if result.status == "complete" else 1


def _ms(value) -> str:
    return "-" if value is None else f"{value:.1f} ms"


def _worst(legs, key: str):
    """The smallest ``clearance[key]`` over the legs (None when no leg has it)."""
    values = [leg.clearance.get(key) for leg in legs if leg.clearance.get(key) is not None]
    return min(values, default=None)
