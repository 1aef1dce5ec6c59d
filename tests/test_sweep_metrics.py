"""A mission's row of metrics, checked against plain loops over hand-made legs and logs."""
from types import SimpleNamespace

import numpy as np

from ompl_lqr.sweep import metrics as mx


def _leg(tmp_path, name, status="ok", clearance=None, placement=None, grasp=None, solve=(), u=None, planning=None,
         statuses=None):
    files = {}
    if u is not None:
        path = tmp_path / f"{name}_log.npz"
        np.savez(path, solve_time=np.asarray(solve, float), u=np.asarray(u, float), t=0.1 * np.arange(len(u) + 1))
        files["flown_log"] = path.name
    return SimpleNamespace(name=name, status=status, clearance=clearance or {}, placement_error_m=placement,
                           grasp_error_m=grasp, files=files, planning=planning or {},
                           tracking={"position_error_m": {"max": 0.01 * len(name)}, "status_counts": statuses or {}})


def test_mission_metrics_aggregate_the_legs(tmp_path):
    rng = np.random.default_rng(3)
    u1, u2 = rng.normal(size=(4, 8)), rng.normal(size=(3, 8))
    s1, s2 = [0.01, 0.2, 0.05, 0.02], [0.3, 0.001, 0.002]
    legs = [
        _leg(tmp_path, "00_to_printer_part0", clearance={"min_clearance_m": 0.2, "base_m": 0.3, "arm_m": 0.2},
             solve=s1, u=u1, planning={"planning_time_s": 1.5, "attempts": 1, "tree_size": 40},
             statuses={"ok": 3, "max_iter": 1}),
        _leg(tmp_path, "01_grasp_part0", clearance={"min_clearance_m": 0.15, "base_m": 0.15, "arm_m": 0.4},
             grasp=0.003, solve=s2, u=u2),
        _leg(tmp_path, "02_to_place_part0", status="failed",
             clearance={"min_clearance_m": -0.02, "base_m": 0.1, "arm_m": 0.3, "part_m": -0.02}, placement=0.01,
             planning={"planning_time_s": 0.5, "attempts": 2, "tree_size": 60}),
    ]
    result = SimpleNamespace(legs=legs, tasks=[1, 2], parts_placed=0, status="failed",
                             timeline=SimpleNamespace(end_time=12.5))
    row = mx.mission_metrics(result, tmp_path, control_period=0.1)
    times = np.concatenate([s1, s2]) * 1e3
    energy = sum(float((u[k] ** 2).sum()) * 0.1 for u in (u1, u2) for k in range(len(u)))
    assert row["success"] is False and row["failed_leg"] == "02_to_place_part0"
    assert (row["parts_planned"], row["legs_flown"], row["mission_time_s"]) == (2, 3, 12.5)
    assert (row["min_clearance_m"], row["clearance_base_m"], row["clearance_arm_m"], row["clearance_part_m"]) == \
        (-0.02, 0.1, 0.2, -0.02)
    assert (row["max_placement_error_m"], row["max_grasp_error_m"]) == (0.01, 0.003)
    assert row["max_tracking_error_m"] == max(0.01 * len(leg.name) for leg in legs)
    assert (row["tree_size"], row["planning_attempts"], row["planning_time_s"]) == (100, 3, 2.0)
    assert row["flagged_steps"] == 1 and row["mpc_steps"] == 7
    assert abs(row["control_energy"] - energy) < 1e-9
    assert row["mpc_solve_median_ms"] == np.median(times) and row["mpc_solve_max_ms"] == 300.0
    assert row["deadline_misses"] == sum(1 for t in times if t > 100.0) == 2
    assert np.allclose(row["mpc_solve_times_ms"], times, rtol=1e-6)
    assert set(row) == set(mx.metric_names("mission"))


def test_timing_columns_are_the_time_measures():
    timing = mx.timing_columns("mission")
    assert {"wall_time_s", "worker", "planning_time_s", "mpc_solve_times_ms", "deadline_misses"} <= timing
    assert not {"success", "min_clearance_m", "tree_size", "control_energy", "run", "seed"} & timing
    assert mx.timing_columns("plan") >= {"planning_time_s", "wall_time_s"}
