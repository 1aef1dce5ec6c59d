"""The results table's columns and the metrics of one run.

Every row has the common columns (run, seed, the factor columns, status, message, wall time,
worker), then the metrics of its kind. ``timing`` columns measure time (or count events defined by
time, like deadline misses); they are the columns allowed to differ between two executions of
the same run (``--serial`` vs Ray, a quiet vs a loaded machine).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

STATUSES = ("ok", "failed", "timeout", "error")   # ok: success; failed: ran, did not succeed


@dataclass(frozen=True)
class Column:
    name: str
    type: str          # bool | int | float | str | floats (a list of numbers per row)
    help: str
    timing: bool = False


COMMON = (
    Column("run", "int", "run index (the design's order)"),
    Column("seed", "int", "the run's seed"),
    Column("status", "str", "ok (succeeded) | failed (ran, did not succeed) | timeout | error"),
    Column("message", "str", "why, in one line, when not ok"),
    Column("wall_time_s", "float", "the run's wall time [s]", timing=True),
    Column("cpu_time_s", "float", "CPU time of the run's process [s] (isolate: fork; its cost on an idle core)",
           timing=True),
    Column("worker", "str", "host:pid of the worker that ran it", timing=True),
)

MISSION = (
    Column("success", "bool", "every part placed, every leg clear and within tolerance"),
    Column("parts_planned", "int", "parts in the run's structure"),
    Column("parts_placed", "int", "parts released at their target"),
    Column("legs_flown", "int", "legs attempted (the mission stops at the first failed leg)"),
    Column("failed_leg", "str", "the leg that failed ('' when none)"),
    Column("mission_time_s", "float", "simulated mission time [s]"),
    Column("min_clearance_m", "float", "smallest clearance of any body over every flown leg [m]"),
    Column("clearance_base_m", "float", "smallest clearance of the base ball [m]"),
    Column("clearance_arm_m", "float", "smallest clearance of the arm's links [m]"),
    Column("clearance_part_m", "float", "smallest clearance of a carried part [m]"),
    Column("max_placement_error_m", "float", "largest |end-effector - target| at a release [m]"),
    Column("max_grasp_error_m", "float", "largest |end-effector - part| at a grasp [m]"),
    Column("max_tracking_error_m", "float", "largest base position error against the reference [m]"),
    Column("tree_size", "int", "planner tree states, summed over the planned legs"),
    Column("control_energy", "float", "sum over legs of the integral of |u|^2 dt (input units^2 s)"),
    Column("flagged_steps", "int", "control steps whose controller status was not ok (failed, iteration limit, ...)"),
    Column("planning_reproducible", "bool", "every leg's planner stopped by itself or by an iteration budget, "
           "not the wall clock (null: the mission does not say)"),
    Column("planning_time_s", "float", "planning wall time summed over legs [s]", timing=True),
    Column("planning_attempts", "int", "planner calls (retries double the budget)", timing=True),
    Column("mpc_steps", "int", "control steps flown"),
    Column("mpc_solve_median_ms", "float", "median controller solve time [ms]", timing=True),
    Column("mpc_solve_p95_ms", "float", "95th percentile controller solve time [ms]", timing=True),
    Column("mpc_solve_max_ms", "float", "largest controller solve time [ms]", timing=True),
    Column("deadline_misses", "int", "control steps whose solve took longer than the control period", timing=True),
    Column("time_guard_steps", "int", "control steps the solver's wall-clock guard stopped (the flight then "
           "depends on the load; 0 with controller.realtime.guard: false)", timing=True),
    Column("mpc_solve_times_ms", "floats", "every control step's solve time [ms] (for the CDF)", timing=True),
)

PLAN = (
    Column("success", "bool", "an exact solution, smoothed and re-timed to the goal"),
    Column("tree_size", "int", "planner tree states"),
    Column("lqr_cost", "float", "the planner's path cost"),
    Column("smoothing_gain", "float", "relative length removed by smoothing"),
    Column("settling_time_s", "float", "LQR re-timing settling time [s]"),
    Column("retimed_duration_s", "float", "duration of the re-timed trajectory [s]"),
    Column("min_clearance_m", "float", "smallest clearance of the re-timed trajectory [m]"),
    Column("planning_time_s", "float", "planning wall time [s]", timing=True),
    Column("planning_attempts", "int", "planner calls (retries double the budget)", timing=True),
)

METRICS = {"mission": MISSION, "plan": PLAN}


def metric_names(kind: str) -> list[str]:
    return [c.name for c in METRICS[kind]]


def timing_columns(kind: str) -> set[str]:
    return {c.name for c in COMMON + METRICS[kind] if c.timing}


# ---------------------------------------------------------------------------- a mission's metrics
def mission_metrics(result, out_dir: str | Path, control_period: float) -> dict:
    """The mission metrics of a finished :class:`~ompl_lqr.mission.assembly.MissionResult` whose
    legs wrote their logs under ``out_dir``."""
    legs = result.legs
    clearance = {key: _least(leg.clearance.get(key) for leg in legs)
                 for key in ("min_clearance_m", "base_m", "arm_m", "part_m")}
    solve, energy, steps = [], 0.0, 0
    for leg in legs:
        log_file = leg.files.get("flown_log")
        if not log_file:
            continue
        with np.load(Path(out_dir) / log_file, allow_pickle=False) as log:
            solve.append(np.asarray(log["solve_time"], float) * 1e3)
            u, t = np.asarray(log["u"], float), np.asarray(log["t"], float)
        if len(u):
            energy += float(np.sum(u**2) * (t[1] - t[0] if len(t) > 1 else control_period))
        steps += len(u)
    times = np.concatenate(solve) if solve else np.zeros(0)
    failed = next((leg.name for leg in legs if leg.status == "failed"), "")
    return {
        "success": result.status == "complete",
        "parts_planned": len(result.tasks),
        "parts_placed": result.parts_placed,
        "legs_flown": len(legs),
        "failed_leg": failed,
        "mission_time_s": float(result.timeline.end_time),
        "min_clearance_m": clearance["min_clearance_m"],
        "clearance_base_m": clearance["base_m"],
        "clearance_arm_m": clearance["arm_m"],
        "clearance_part_m": clearance["part_m"],
        "max_placement_error_m": _most(leg.placement_error_m for leg in legs),
        "max_grasp_error_m": _most(leg.grasp_error_m for leg in legs),
        "max_tracking_error_m": _most((leg.tracking.get("position_error_m") or {}).get("max") for leg in legs),
        "tree_size": int(sum(leg.planning.get("tree_size", 0) for leg in legs)),
        "control_energy": energy,
        "flagged_steps": int(sum(sum(n for s, n in (leg.tracking.get("status_counts") or {}).items()
                                            if s != "ok") for leg in legs)),
        "planning_reproducible": _all(leg.planning.get("reproducible") for leg in legs if leg.planning),
        "planning_time_s": float(sum(leg.planning.get("planning_time_s", 0.0) for leg in legs)),
        "planning_attempts": int(sum(leg.planning.get("attempts", 0) for leg in legs)),
        "mpc_steps": int(steps),
        "mpc_solve_median_ms": _stat(np.median, times),
        "mpc_solve_p95_ms": _stat(lambda a: np.percentile(a, 95), times),
        "mpc_solve_max_ms": _stat(np.max, times),
        "deadline_misses": int(np.count_nonzero(times > control_period * 1e3)),
        "time_guard_steps": int(sum((leg.tracking.get("realtime") or {}).get("time_guard_steps", 0) for leg in legs)),
        "mpc_solve_times_ms": times.astype(np.float32).tolist(),
    }


def plan_metrics(planned) -> dict:
    """The metrics of a :class:`~ompl_lqr.mission.legs.PlannedLeg`."""
    s = planned.stats
    return {"success": True, "tree_size": int(s["tree_size"]), "lqr_cost": float(s["lqr_cost"]),
            "smoothing_gain": float(s["smoothing_gain"]), "settling_time_s": float(s["settling_time_s"]),
            "retimed_duration_s": float(s["retimed_duration_s"]),
            "min_clearance_m": float(s["retime_min_clearance_m"]),
            "planning_time_s": float(s["planning_time_s"]), "planning_attempts": int(s["attempts"])}


def _all(values):
    """True / False over the values given, None when none is (the mission does not report it)."""
    found = [bool(v) for v in values if v is not None]
    return all(found) if found else None


def _least(values):
    found = [float(v) for v in values if v is not None]
    return min(found) if found else None


def _most(values):
    found = [float(v) for v in values if v is not None]
    return max(found) if found else None


def _stat(fn, arr):
    return float(fn(arr)) if len(arr) else None
