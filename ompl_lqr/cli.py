"""ompl-lqr: LQR-RRT* planning in OMPL, tracked by LTV-MPC and nonlinear MPC.

Each command lives in ``ompl_lqr/commands/<name>.py`` and provides ``add_arguments(parser)`` and
``run(args) -> int``; ``--seed`` and ``-v/-q`` are common to all of them.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .errors import OmplLqrError

# (command, module, one-line help)
COMMANDS = [
    ("assemble", "assemble", "the main job: the paper's on-orbit assembly mission (plan, smooth, re-time, fly every leg)"),
    ("plan", "plan", "plan a scene's leg, smooth it by shortcutting, re-time it with LQR"),
    ("track", "track", "fly a timed trajectory on the simulated robot with lqr / ltv-mpc / nmpc"),
    ("bench", "bench", "OMPL Benchmark of the planners on the shipped scenes, Planner Arena database"),
    ("sweep", "sweep", "Monte-Carlo sweep: many missions (seeds, errors, planners, controllers) on Ray, one results table"),
    ("bench-mpc", "bench_mpc", "time every tracking controller on one closed-loop run past 5 keep-outs"),
    ("demo", "demo", "a quick check: the robot model's summary and an LQR about hover"),
]


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--seed", type=int, default=1, help="seed for every random choice (default 1)")
    noise = common.add_mutually_exclusive_group()
    noise.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    noise.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser = argparse.ArgumentParser(prog="ompl-lqr", description=__doc__.splitlines()[0], parents=[common],
                                     epilog="Run 'ompl-lqr COMMAND --help' for a command's options.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module, help_text in COMMANDS:
        mod = importlib.import_module(f".commands.{module}", __package__)
        p = sub.add_parser(name, help=help_text, description=(mod.__doc__ or help_text).strip(), parents=[common])
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.INFO if verbose <= 1 else logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_DEBUG if verbose >= 2 else ou.LOG_WARN)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    configure_logging(args.verbose, args.quiet)
    from .seeding import seed_everything

    seed_everything(args.seed)
    try:
        return int(args._run(args) or 0)
    except OmplLqrError as exc:
        print(f"ompl-lqr {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ompl-lqr {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
