"""Where the shipped data (robots, scenes) and named planner configurations live.

In a wheel they are installed inside the package (``ompl_lqr/data``, ``ompl_lqr/planners``); in a
source checkout or an editable install they are the repository's top-level ``data/`` and ``planners/``.
"""
from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def _locate(name: str) -> Path:
    for candidate in (_PKG / name, _PKG.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"ompl-lqr resource folder {name!r} not found next to {_PKG}")


def data_dir() -> Path:
    """The folder of shipped robots (``robots/``) and scenes (``scenes/``)."""
    return _locate("data")


def planners_dir() -> Path:
    """The folder of named planner configurations."""
    return _locate("planners")


def robot_file(name: str) -> Path:
    """The YAML description of a shipped robot by name (``astrobee_arm``, ``astrobee_real``)."""
    return data_dir() / "robots" / f"{name}.yaml"


def manoeuvre_file(name: str) -> Path:
    """A shipped attitude manoeuvre by name (without ``.yaml``; ``data/manoeuvres/``)."""
    return data_dir() / "manoeuvres" / f"{name}.yaml"


def scene_file(name: str) -> Path:
    """A shipped scene by name (without ``.yaml``)."""
    return data_dir() / "scenes" / f"{name}.yaml"
