"""Fault-severity sweep: the assembly mission under each injected fault kind at growing severity.

    python bench/faults.py                     # 2-part mission, every kind, stop a kind at its first failure
    python bench/faults.py --parts 10 --only documented   # the documented severities on the 10-part mission
    python bench/faults.py --kinds solver,impulse --out out/faults

Each run is `AssemblyMission` (the defaults of `ompl-lqr assemble`: LQR-RRT* 500 iterations per
leg, nonlinear MPC with PANOC, inputs one step late, real-time budgets) with the scenario's
`faults:` section set to one kind and severity. A run "works" when the mission completes: every
leg's flown path clear of every keep-out (arm, base and carried part) and every part within the
placement tolerance. Writes faults.md (a table) and faults.json to --out and prints the table.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

# (kind, severity label, faults: section); severities in increasing order per kind
SWEEP = {
    "solver": [(f"p = {p:g}", {"solver": {"kind": "nan", "probability": p}}) for p in (0.1, 0.3, 0.5, 0.7, 0.9, 1.0)],
    "actuator": [(f"x {s:g} from t = 0", {"actuator": {"at": 0.0, "scale": s, "inputs": ["force", "torque"]}})
                 for s in (0.9, 0.75, 0.6, 0.5, 0.25)],
    "mismatch": [(f"{d:+.0%} mass and inertia, payload unknown",
                  {"mismatch": {"mass": d, "inertia": d, "payload_known": False}}) for d in (0.2, -0.2, 0.5, -0.5, 1.0, 2.0)],
    "noise": [(f"sigma {s:g} m / rad ({s / 2:g} on rates)",
               {"noise": {"position": s, "attitude": s, "linear_velocity": s / 2, "attitude_rate": s / 2}})
              for s in (0.002, 0.005, 0.01, 0.02, 0.05)],
    "impulse": [(f"{j:g} N s every 10 s", {"impulse": {"impulse": [j, 0.6 * j, -0.3 * j], "every": 10.0, "first": 5.0}})
                for j in (0.1, 0.2, 0.5, 1.0, 2.0)],
}
# the severities each kind is documented to survive on the 10-part mission (indices into SWEEP;
# docs/benchmarks.md, "Fault injection")
DOCUMENTED = {"solver": [1], "actuator": [1], "mismatch": [0, 1], "noise": [1], "impulse": [1]}


def run_one(parts: int, faults: dict, out: Path, seed: int) -> dict:
    from ompl_lqr.mission.assembly import AssemblyMission
    from ompl_lqr.mission.scenario import Scenario

    scenario = Scenario.load().with_overrides(parts=parts, faults={"seed": seed, **faults})
    start = time.perf_counter()
    result = AssemblyMission(scenario, out, seed=seed, progress=False).run()
    wall = time.perf_counter() - start
    clear = [leg.clearance.get("min_clearance_m") for leg in result.legs if leg.clearance.get("min_clearance_m") is not None]
    errors = [leg.placement_error_m for leg in result.legs if leg.placement_error_m is not None]
    flags: dict = {}
    for leg in result.legs:
        for k, v in (leg.tracking.get("flag_counts") or {}).items():
            flags[k] = flags.get(k, 0) + v
    rt = result.realtime()
    return {"status": result.status, "reason": result.reason, "parts_placed": result.parts_placed, "parts": parts,
            "min_clearance_m": min(clear) if clear else None, "max_placement_error_m": max(errors) if errors else None,
            "violations": sum(1 for leg in result.legs if leg.clearance and not leg.clearance.get("clear", True)),
            "deadline_misses": rt["misses"], "cpu_misses": rt["cpu_misses"], "cpu_max_ms": rt["cpu_ms"]["max"],
            "time_guard_steps": rt["time_guard_steps"], "flags": flags,
            "wall_s": wall}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", type=int, default=2)
    parser.add_argument("--kinds", default=",".join(SWEEP))
    parser.add_argument("--only", choices=("all", "documented"), default="all",
                        help="documented: only each kind's documented severity (DOCUMENTED)")
    parser.add_argument("--keep-going", action="store_true", help="do not stop a kind at its first failure")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="out/faults")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    from ompl import util as ou

    from ompl_lqr.seeding import seed_everything

    ou.setLogLevel(ou.LOG_NONE)
    seed_everything(args.seed)
    out = Path(args.out)
    rows = []
    for kind in [k.strip() for k in args.kinds.split(",") if k.strip()]:
        levels = SWEEP[kind] if args.only == "all" else [SWEEP[kind][i] for i in DOCUMENTED[kind]]
        for i, (label, faults) in enumerate(levels):
            row = {"kind": kind, "severity": label, "faults": faults,
                   **run_one(args.parts, faults, out / "runs" / f"{kind}_{i}", args.seed)}
            rows.append(row)
            print(_line(row), flush=True)
            if row["status"] != "complete" and not args.keep_going and args.only == "all":
                break
    load = os.getloadavg()
    head = (f"`python bench/faults.py --parts {args.parts} --kinds {args.kinds} --only {args.only}`, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}\n\n")
    table = "\n".join(["| kind | severity | status | parts | min clearance [m] | max placement error [m] | "
                       "deadline misses (wall / CPU) | guard bound | fault flags |", "|" + "---|" * 9]
                      + [_line(r) for r in rows])
    out.mkdir(parents=True, exist_ok=True)
    (out / "faults.md").write_text(head + table + "\n")
    (out / "faults.json").write_text(json.dumps(rows, indent=2, default=float) + "\n")
    print(f"wrote {out / 'faults.md'}")
    return 0


def _line(r: dict) -> str:
    fmt = (lambda v, f: "-" if v is None else f.format(v))
    injected = ", ".join(f"{k} {v}" for k, v in sorted(r["flags"].items())
                         if k.startswith("injected_") or k in ("actuator_degraded", "shifted_plan", "lqr", "simulator_fallback"))
    status = r["status"] if r["status"] == "complete" else f"**{r['status']}** ({r['reason'][:90]})"
    return (f"| {r['kind']} | {r['severity']} | {status} | {r['parts_placed']}/{r['parts']} | "
            f"{fmt(r['min_clearance_m'], '{:.3f}')} | {fmt(r['max_placement_error_m'], '{:.4f}')} | "
            f"{r['deadline_misses']} / {r['cpu_misses']} | {r['time_guard_steps']} | {injected} |")


if __name__ == "__main__":
    sys.exit(main())
