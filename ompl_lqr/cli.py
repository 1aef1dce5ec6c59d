"""ompl-lqr: LQR-RRT* planning in OMPL, tracked by LTV-MPC and nonlinear MPC.

Each command lives in ``ompl_lqr/commands/<name>.py`` and provides ``add_arguments(parser)`` and
``run(args) -> int``; ``--seed``, ``-v/-q`` and ``--debug`` are common to all of them.

Exit codes (docs/errors.md): 0 done; 1 the work ran but did not succeed (a mission that did not
complete); 2 an error, reported as ONE line on stderr naming the file, the field and the value (bad
flags, bad files, no exact plan, an unwritable output folder); 3 an internal error (a bug: one line,
``--debug`` shows the traceback); 130 interrupted (Ctrl-C; a second Ctrl-C stops at once).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading

from .commands import argtypes
from .errors import OmplLqrError, one_line

EXIT_FAILED, EXIT_ERROR, EXIT_INTERNAL, EXIT_INTERRUPTED = 1, 2, 3, 130

# (command, module, one-line help)
COMMANDS = [
    ("assemble", "assemble", "the main job: the paper's on-orbit assembly mission (plan, smooth, re-time, fly every leg)"),
    ("plan", "plan", "plan a scene's leg, smooth it by shortcutting, re-time it with LQR"),
    ("track", "track", "fly a timed trajectory on the simulated robot with lqr / ltv-mpc / nmpc"),
    ("bench", "bench", "OMPL Benchmark of the planners on the benchmark scenes (plans flown and checked), Planner Arena database"),
    ("sweep", "sweep", "Monte-Carlo sweep: many missions (seeds, errors, planners, controllers) on Ray, one results table"),
    ("bench-mpc", "bench_mpc", "time every tracking controller on one closed-loop run past 5 keep-outs"),
    ("demo", "demo", "a quick check: the robot model's summary and an LQR about hover"),
]


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (argparse prints the usage block first) and exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_ERROR, f"{self.prog}: error: {one_line(message)} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    common = Parser(add_help=False)
    common.add_argument("--seed", type=argtypes.seed, default=1,
                        help=f"seed for every random choice, 0..{argtypes.SEED_MAX} (default 1)")
    common.add_argument("--debug", action="store_true", help="show the traceback of an error")
    noise = common.add_mutually_exclusive_group()
    noise.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    noise.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser = Parser(prog="ompl-lqr", description=__doc__.splitlines()[0], parents=[common],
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
    with _interrupt_handling(f"ompl-lqr {args.command}"):
        return _run(args)


def _run(args) -> int:
    prefix = f"ompl-lqr {args.command}"
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OmplLqrError as exc:
        if args.debug:
            raise
        print(f"{prefix}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:   # a file we read or write: missing, unreadable, full disk, ...
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{prefix}: error: {where}{exc.strerror or one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as exc:  # a bug: one line here, the traceback with --debug
        if args.debug:
            raise
        print(f"{prefix}: internal error: {type(exc).__name__}: {one_line(exc)[:300]} "
              f"(run again with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


class _interrupt_handling:
    """The first Ctrl-C raises KeyboardInterrupt as usual, so the command can stop cleanly (record
    its status, remove temp files); a second one while that runs exits at once with code 130
    instead of raising a traceback from inside the clean-up. The previous handler is restored."""

    def __init__(self, prefix: str):
        self.prefix, self.previous = prefix, None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._first)
        return self

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)

    def _first(self, signum, frame):
        signal.signal(signal.SIGINT, self._second)
        raise KeyboardInterrupt

    def _second(self, signum, frame):
        sys.stdout.flush()
        os.write(2, f"{self.prefix}: interrupted twice, stopping now\n".encode())
        os._exit(EXIT_INTERRUPTED)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
