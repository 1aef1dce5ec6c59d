"""The benchmark table: per planner (and scene view) the exact-solution rate, the flown success
rate (exact, re-timed to the goal and no flown collision), first-solution times and the medians
of the flown trajectory's figures over its successful runs; LQR-RRT*'s flown cost against the best
stock planner's."""
from __future__ import annotations

import math

import numpy as np

FIGURES = ("lqr_cost", "control_effort", "settling_time", "min_clearance", "flown_min_clearance",
           "smoothing_length_gain")


def row_label(record) -> str:
    return record.planner if record.view == "motion" else f"{record.planner}+{record.view}"


def summarise(records, db_first: dict) -> dict:
    """label -> success rates, first-solution times, medians of the flown figures (module doc)."""
    table: dict[str, dict] = {}
    for r in records:
        first = r.first_solution_time
        if first is None and r.solved:
            first = db_first.get((r.experiment, r.planner, r.run), r.time)
        row = table.setdefault(row_label(r), {"experiment": r.experiment, "planner": r.planner, "view": r.view,
                                               "ours": r.ours,
                                               "runs": 0, "exact": 0, "flown_success": 0, "flown_collisions": 0,
                                               "ended_early": 0, "first_solution_times": [],
                                               **{key: [] for key in FIGURES}})
        row["runs"] += 1
        row["exact"] += int(r.exact)
        ok = bool(r.exact and r.post.get("flown_success", False))
        row["flown_success"] += int(ok)
        row["flown_collisions"] += int(bool(r.post.get("flown_collision", False)))
        row["ended_early"] += int(r.ended_early)
        row["first_solution_times"].append(first if (r.exact and first is not None) else math.inf)
        for key in FIGURES:
            if ok and key in r.post:
                row[key].append(float(r.post[key]))
    for row in table.values():
        n = row["runs"]
        row["success_rate"] = row["exact"] / n if n else 0.0
        row["flown_success_rate"] = row["flown_success"] / n if n else 0.0
        for key in ("first_solution_times",) + FIGURES:
            vals = [v for v in row[key] if np.isfinite(v)]
            row[f"median_{key}"] = float(np.median(vals)) if vals else None
    compare_to_stock(table)
    return table


def compare_to_stock(table: dict) -> None:
    """Adds ``cost_to_best_stock`` (median flown LQR cost / the lowest stock median, any view) to
    every row, and the best stock row's label as ``best_stock``."""
    stock = {k: r["median_lqr_cost"] for k, r in table.items()
             if not r["ours"] and r["median_lqr_cost"] is not None}
    best = min(stock, key=stock.get) if stock else None
    for row in table.values():
        c = row["median_lqr_cost"]
        row["best_stock"] = best
        row["cost_to_best_stock"] = c / stock[best] if best is not None and c is not None else None
