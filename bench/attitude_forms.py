"""The old (ZYX Euler + rates) and new (so3: rotation vector + body rates) attitude forms on one
manoeuvre both can fly (docs/benchmarks.md, "Attitude forms"), and the so3 manoeuvres only it can.

    python bench/attitude_forms.py                         # turn_60 with nmpc and ltv-mpc, both forms
    python bench/attitude_forms.py --manoeuvre pitch_flip --forms so3 --controllers ltv-mpc nmpc

Per (form, controller): the final attitude / position / body-rate errors, the solve-time median
and p95 [ms] (the controller's own clock: noisy on a shared machine, quote the load) and the step
statuses. Writes a markdown table to stdout.
"""
import argparse
import os

import numpy as np

from ompl_lqr.mission.manoeuvre import Manoeuvre


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--manoeuvre", default="turn_60")
    ap.add_argument("--forms", nargs="+", default=["euler", "so3"], choices=["euler", "so3"])
    ap.add_argument("--controllers", nargs="+", default=["nmpc", "ltv-mpc"])
    args = ap.parse_args(argv)
    print(f"manoeuvre {args.manoeuvre}; load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}\n")
    print("| form | controller | final attitude error [rad] | final position error [m] | final body rate [rad/s] "
          "| solve median [ms] | solve p95 [ms] | steps (statuses) | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for form in args.forms:
        man = Manoeuvre.load(args.manoeuvre, attitude_form=form)
        for name in args.controllers:
            log, rep = man.fly(name)
            p95 = float(np.percentile(log.solve_time, 95) * 1e3)
            statuses = ", ".join(f"{k} {v}" for k, v in rep["status_counts"].items())
            print(f"| {form} | {name} | {rep['final_attitude_error_rad']:.2e} | {rep['final_position_error_m']:.2e} "
                  f"| {rep['final_body_rate_rad_s']:.2e} | {rep['solve_time_median_ms']:.2f} | {p95:.2f} "
                  f"| {rep['steps']} ({statuses}) | {rep['wall_s']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
