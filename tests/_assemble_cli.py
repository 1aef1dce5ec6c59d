"""The `ompl-lqr assemble` arguments as the CLI parses them (its own flags plus the common
--seed / -q), for tests that run the command's ``run`` in process."""
from __future__ import annotations

import argparse

from ompl_lqr.commands import assemble as assemble_command


def parse_assemble(argv: list[str], seed: int = 1) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed", type=int, default=seed)
    parser.add_argument("-q", "--quiet", action="store_true")
    assemble_command.add_arguments(parser)
    return parser.parse_args(argv)
