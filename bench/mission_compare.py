"""Side-by-side figures of `ompl-lqr assemble` runs (docs/benchmarks.md, "Mission on the real Astrobee").

    ompl-lqr assemble --out out/paper                                        # the paper's model
    ompl-lqr assemble --scenario pyramid_assembly_real --out out/real        # the real Astrobee
    python bench/mission_compare.py out/paper out/real                       # markdown table to stdout

Everything is read from each run's summary.json and its legs' flown logs (flown_log.npz): the MPC
solve times of every step, the flown joint rates and the applied inputs against the robot's limits.
"""
import json
import sys
from pathlib import Path

import numpy as np

from ompl_lqr import RobotModel
from ompl_lqr.mission.scenario import Scenario


def figures(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    robot = RobotModel.load(Scenario.from_yaml(out / "scenario.yaml").robot)   # the resolved scenario
    lay, upper = robot.layout, robot.limits.upper   # inputs: force 0:3, torque 3:6, joint torques 6:
    legs = summary["legs"]
    solve, rates, usage, saturated, steps = [], [], [], 0, 0
    for leg in legs:
        log = np.load(out / leg["files"]["flown_log"])
        solve.append(log["solve_time"] * 1e3)
        rates.append(np.abs(log["x"][:, lay.joint_rates]).max())
        u = np.abs(log["u"]) / upper
        usage.append(u.max(axis=0))
        saturated += int((u >= 1 - 1e-9).any(axis=1).sum())
        steps += len(u)
    solve = np.concatenate(solve)
    planned = [leg for leg in legs if leg["planning"]]
    clearance = {key: min(leg["clearance"][key] for leg in legs if leg["clearance"].get(key) is not None)
                 for key in ("min_clearance_m", "base_m", "arm_m", "part_m")}
    usage = np.max(usage, axis=0)
    return {
        "robot": robot.name, "status": summary["status"], "parts": f"{summary['parts_placed']} / {summary['parts_planned']}",
        "wall": summary["wall_time_s"], "mission": summary["mission_time_s"], "legs": len(legs),
        "plan": [leg["planning"]["planning_time_s"] for leg in planned],
        "settling": [leg["planning"]["settling_time_s"] for leg in planned],
        "mpc_median": float(np.median(solve)), "mpc_p95": float(np.percentile(solve, 95)),
        "mpc_max": float(solve.max()), "leg_means": [leg["tracking"]["solve_time_ms"]["mean"] for leg in legs],
        "clearance": clearance,
        "tracking": max(leg["tracking"]["position_error_m"]["max"] for leg in legs),
        "retries": sum(leg["planning"].get("attempts", 1) - 1 for leg in planned),
        "placement": max(leg["placement_error_m"] for leg in legs if leg["placement_error_m"] is not None),
        "joint_rate": float(np.max(rates)), "usage": usage, "saturated": saturated, "steps": steps,
        "mass": robot.total_mass(),
    }


def row(label: str, cells) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def main(paths) -> None:
    runs = [figures(Path(p)) for p in paths]
    print("| measure | " + " | ".join(f"`{r['robot']}`" for r in runs) + " |")
    print("|---|" + "---|" * len(runs))
    rng = lambda v, f="{:.1f}": f"{f.format(min(v))}-{f.format(max(v))}"
    lines = [
        ("total mass [kg]", lambda r: f"{r['mass']:.4g}"),
        ("status, parts placed", lambda r: f"{r['status']}, {r['parts']}"),
        ("wall time [s] (summary.json)", lambda r: f"{r['wall']:.0f}"),
        ("simulated flight [s], legs", lambda r: f"{r['mission']:.1f}, {r['legs']}"),
        ("planning per planned leg [s] (re-plans after a budget found no path)",
         lambda r: rng(r["plan"], "{:.2f}") + f" ({r['retries']})"),
        ("LQR settling per planned leg [s]", lambda r: rng(r["settling"])),
        ("MPC solve, all steps: median / p95 / max [ms]",
         lambda r: f"{r['mpc_median']:.2f} / {r['mpc_p95']:.1f} / {r['mpc_max']:.0f}"),
        ("MPC solve, per-leg means [ms]", lambda r: rng(r["leg_means"])),
        ("min clearance [m] (base / arm / carried part)",
         lambda r: "{:.3f} ({:.3f} / {:.3f} / {:.3f})".format(*r["clearance"].values())),
        ("max placement error [mm]", lambda r: f"{1e3 * r['placement']:.1f}"),
        ("max base position tracking error [m]", lambda r: f"{r['tracking']:.3f}"),
        ("max flown joint rate [rad/s]", lambda r: f"{r['joint_rate']:.3f}"),
        ("peak input / limit: force, torque, joint torque",
         lambda r: "{:.2f}, {:.2f}, {:.2f}".format(r["usage"][0:3].max(), r["usage"][3:6].max(), r["usage"][6:].max())),
        ("steps with an input at its limit", lambda r: f"{r['saturated']} of {r['steps']}"),
    ]
    for label, cell in lines:
        print(row(label, [cell(r) for r in runs]))


if __name__ == "__main__":
    main(sys.argv[1:] or ["out/paper", "out/real"])
