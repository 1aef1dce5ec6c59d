"""Benchmark the tracking controllers (nonlinear MPC variants, LTV-MPC, LQR) on one fixed closed-loop
run past five ellipsoidal keep-outs; writes bench-mpc.md and bench-mpc.json to --out."""
from __future__ import annotations

from ..errors import InputError
from ..output_dir import check_output_dir
from . import argtypes


def add_arguments(parser) -> None:
    from ..bench.mpc import CONTROLLERS

    parser.add_argument("--robot", default="astrobee_arm", help="shipped robot name or YAML/URDF path")
    parser.add_argument("--steps", type=argtypes.positive_int, default=200, help="closed-loop steps of 0.1 s (default 200)")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS),
                        help=f"comma-separated subset of {','.join(CONTROLLERS)} (default all)")
    parser.add_argument("--out", default="out/bench-mpc", help="output folder (default out/bench-mpc)")
    parser.add_argument("--delay", default="step", metavar="MODEL",
                        help="computation delay: step (one control step late, default: reproducible), measured "
                             "(each step's computation time), a fixed latency in seconds, or none (instant inputs)")
    parser.add_argument("--no-budgets", action="store_true",
                        help="no real-time iteration caps or wall-clock guard (the solvers' own defaults)")


def run(args) -> int:
    from ..bench import mpc
    from ..model import RobotModel

    check_output_dir(args.out)
    labels = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = [c for c in labels if c not in mpc.CONTROLLERS]
    if not labels or unknown:
        raise InputError("--controllers", args.controllers, f"choose from {', '.join(mpc.CONTROLLERS)}")
    from ..control.realtime import ComputationDelay

    delay = ComputationDelay.parse(args.delay)
    robot = RobotModel.load(args.robot)
    results = mpc.run_benchmark(robot, labels, steps=args.steps, delay=delay, budgets=not args.no_budgets)
    command = (f"ompl-lqr bench-mpc --steps {args.steps} --controllers {','.join(labels)} --delay {args.delay}"
               + (" --no-budgets" if args.no_budgets else ""))
    paths = mpc.write_results(results, args.out, args.steps, command=command)
    print(mpc.markdown_table(results, args.steps))
    print(f"wrote {paths['markdown']} and {paths['json']}")
    return 0
