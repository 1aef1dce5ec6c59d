"""Shared fixtures and optional-dependency markers."""
from __future__ import annotations

import os
import shutil
import sys

import numpy as np
import pytest

from ompl_lqr.model import RobotModel

HAVE_CC = shutil.which("gcc") is not None or shutil.which("cc") is not None
HAVE_CHROMIUM = shutil.which("chromium") is not None or shutil.which("chromium-browser") is not None


def pytest_collection_modifyitems(config, items):
    skip_cc = pytest.mark.skip(reason="no C compiler (gcc/cc) on PATH: CasADi code generation cannot be built")
    skip_browser = pytest.mark.skip(reason="headless Chromium is not installed (apt-get install chromium)")
    for item in items:
        if "compiler" in item.keywords and not HAVE_CC:
            item.add_marker(skip_cc)
        if "browser" in item.keywords and not HAVE_CHROMIUM:
            item.add_marker(skip_browser)


@pytest.fixture(scope="session")
def astrobee() -> RobotModel:
    """The paper's Astrobee + 2-DOF arm (Table 1). Session-wide: do not leave a payload on it."""
    return RobotModel.load("astrobee_arm")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def random_state(robot: RobotModel, rng: np.random.Generator, scale: float = 0.5) -> np.ndarray:
    """A random state away from the Euler singularity (|pitch| < pi/2)."""
    x = rng.normal(size=robot.nx) * scale
    x[robot.layout.attitude] = rng.uniform(-1.2, 1.2, size=3)
    return x


def pytest_sessionfinish(session, exitstatus):
    session.config._ompl_lqr_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the process once pytest has reported. OMPL's nanobind bindings print a 'leaked
    instances' report at interpreter exit for Python planners/checkers still referenced by C++
    shared_ptrs (harmless: the OS frees them); exiting here keeps pytest's summary the last line.
    The exit status is pytest's own."""
    status = getattr(config, "_ompl_lqr_exitstatus", None)
    if status is not None and os.environ.get("OMPL_LQR_KEEP_EXIT_HOOKS") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
