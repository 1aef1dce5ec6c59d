"""A wheel built from the repository carries the data and planner configurations the program needs,
so a non-editable ``pip install .`` works too."""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from ompl_lqr import resources

ROOT = Path(__file__).resolve().parent.parent


def test_resources_resolve_in_a_checkout():
    assert (resources.data_dir() / "robots" / "astrobee_arm.urdf").is_file()
    assert resources.robot_file("astrobee_real").is_file()
    assert (resources.planners_dir() / "lqr_rrtstar.yaml").is_file()


@pytest.mark.slow
def test_wheel_contains_data_and_planners(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path), str(ROOT)],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 and "hatchling" in (proc.stderr + proc.stdout) and "No matching distribution" in proc.stderr:
        pytest.skip("the build backend (hatchling) cannot be downloaded here")
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel = next(tmp_path.glob("ompl_lqr-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = [p.relative_to(ROOT).as_posix() for d in ("data", "planners") for p in (ROOT / d).rglob("*")
               if p.is_file() and "__pycache__" not in p.parts]
    missing = [s for s in shipped if f"ompl_lqr/{s}" not in names]
    assert not missing, f"not in the wheel: {missing}"
    assert "ompl_lqr/cli.py" in names
