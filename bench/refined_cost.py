"""The flown cost before and after LQ refinement, per scene and planner, from one
`ompl-lqr bench --refine` database (every planner's kept flight refined the same way,
docs/smoothing.md "LQ refinement").

    ompl-lqr --seed 1 -q bench --scenes moving_start crossing drifting_part printer_to_site \
        --planners lqr_rrtstar rrtstar rrtconnect --runs 10 --time 5 --refine --out runs/refine
    python bench/refined_cost.py runs/refine/benchmark.db

Medians over each planner's flown successes (a flight that collides or never arrives has no
cost); ``/ best stock`` divides LQR-RRT*'s median by the best stock planner's median of the same
column (unrefined by unrefined, refined by refined), and ``ours refined / stock unrefined`` is the
pipeline comparison (our planner + refinement against a stock planner + the default post-processing).
"""
from __future__ import annotations

import sqlite3
import sys
from collections import defaultdict

import numpy as np


def rows(db: str) -> dict:
    """{scene label: {planner: [(flown success, unrefined cost, refined cost), ...]}}."""
    con = sqlite3.connect(db)
    query = """select e.name, p.name, r.flown_success, r.flown_lqr_cost_unrefined, r.flown_lqr_cost
               from runs r join experiments e on r.experimentid = e.id join plannerConfigs p on r.plannerid = p.id"""
    out: dict = defaultdict(lambda: defaultdict(list))
    for experiment, planner, ok, before, after in con.execute(query):
        scene = experiment.rsplit("-", 1)[0]
        out[scene][planner.removeprefix("geometric_")].append((bool(ok), before, after))
    return out


def _median(values) -> float:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(finite)) if finite else float("nan")


def table(db: str) -> str:
    lines = ["| scene | planner | flown | unrefined | refined | refined / unrefined |", "|---|---|---|---|---|---|"]
    summary = ["", "| scene | ours: unrefined / best stock | refined / best stock refined | "
               "ours refined / best stock unrefined |", "|---|---|---|---|"]
    for scene, planners in rows(db).items():
        med = {}
        for planner, runs in planners.items():
            ok = [r for r in runs if r[0]]
            before, after = _median(r[1] for r in ok), _median(r[2] for r in ok)
            med[planner] = (before, after)
            lines.append(f"| {scene} | {planner} | {len(ok)}/{len(runs)} | {before:.2f} | {after:.2f} | "
                         f"{after / before:.3f} |")
        stock = {p: m for p, m in med.items() if not p.startswith("lqr_")}
        ours = med.get("lqr_rrtstar")
        if ours is None or not stock:
            continue
        best = lambda i: min((m[i] for m in stock.values() if np.isfinite(m[i])), default=float("nan"))
        summary.append(f"| {scene} | {ours[0] / best(0):.3f} | {ours[1] / best(1):.3f} | {ours[1] / best(0):.3f} |")
    return "\n".join(lines + summary)


if __name__ == "__main__":
    print(table(sys.argv[1]))
