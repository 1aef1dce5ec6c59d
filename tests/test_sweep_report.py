"""The sweep report from a results table: sections, figures, spec and versions."""
import json

import numpy as np
import yaml

from ompl_lqr.sweep import results as rs
from ompl_lqr.sweep.report import software_versions, write_report


def test_report_has_every_section_and_its_figures(tmp_path):
    table = rs.ResultsTable(tmp_path, rs.schema("mission", {"controller": "str", "mass_error": "float",
                                                            "initial_state_error": "floats"}))
    rng = np.random.default_rng(0)
    for run in range(30):
        error = float(rng.uniform(-0.2, 0.2))
        ok = abs(error) < 0.15
        table.add({"run": run, "seed": run + 1, "controller": ["lqr", "nmpc"][run % 2], "mass_error": error,
                   "initial_state_error": [0.0, 0.003 * run, 0.004 * run],
                   "status": "ok" if ok else "failed", "message": "" if ok else f"leg 0{run % 3}_to_place: off by {run} m",
                   "success": ok, "min_clearance_m": float(rng.uniform(0.0, 0.2)), "clearance_base_m": 0.2,
                   "max_placement_error_m": abs(error) / 10, "mpc_solve_times_ms": rng.uniform(1, 50, 20).tolist(),
                   "wall_time_s": 2.0, "worker": "h:1"})
    table.compact()
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump({"name": "mc", "kind": "mission", "base": "pyramid_assembly"}))
    (tmp_path / "base.yaml").write_text(yaml.safe_dump({"controller": {"dt": 0.1}}))
    (tmp_path / "versions.json").write_text(json.dumps({"ompl": "2.0.1"}))
    report = write_report(tmp_path).read_text()
    for heading in ("# Sweep mc", "## Success per factor level", "## Where success drops below 95 %",
                    "## Clearance", "## Controller solve times", "## Placement error", "## Runs that did not succeed",
                    "## Spec", "## Software"):
        assert heading in report, heading
    for figure in ("success_by_factor", "clearance", "solve_time_cdf", "placement_vs_mass_error"):
        assert (tmp_path / "figures" / f"{figure}.png").stat().st_size > 1000
    assert "**30 runs**" in report and "| ompl | 2.0.1 |" in report
    assert "| nmpc | 300 |" in report          # 15 runs x 20 steps in the CDF group
    assert "| norm(initial_state_error) | [0, 0.029] | 6 |" in report   # a vector factor by its length, binned
    assert "leg #_to_place" not in report and "failed | leg 0" in report   # grouped, shown by an example


def test_software_versions_name_the_packages():
    v = software_versions()
    assert v["python"] and v["numpy"] and "ray" in v and "pyarrow" in v
