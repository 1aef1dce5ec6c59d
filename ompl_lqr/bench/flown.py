"""What every benchmark run's plan gives when it is flown: the same post-processing for every
planner (:func:`ompl_lqr.planning.postprocess.postprocess`: seeded shortcuts + LQR re-timing of
the 16-state robot from the problem's TRUE start state, its velocity included), then the flown
trajectory checked against the TRUE keep-outs at its own times (moving keep-outs where they are
when the robot passes: a flown collision is a failure), and these figures written into the OMPL
logs as run attributes (:mod:`.arena_log`) together with LQR-RRT*'s progress rows."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from . import arena_log
from .database import config_name
from .scenes import flown_clearance

log = logging.getLogger(__name__)

# run attributes (columns of Planner Arena's ``runs``) every planner's runs carry
RUN_ATTRIBUTES = [("flown success", "BOOLEAN"), ("flown collision", "BOOLEAN"), ("flown lqr cost", "REAL"),
                  ("flown control effort", "REAL"), ("flown duration", "REAL"), ("settling time", "REAL"),
                  ("flown min clearance", "REAL"), ("retimed reached", "BOOLEAN"), ("postprocess seconds", "REAL"),
                  ("flown lqr cost unrefined", "REAL")]     # --refine: the kept flight's cost before refinement
# what LQR-RRT*'s runs add so they read like a stock optimising planner's
OURS_RUN_ATTRIBUTES = [("best cost", "REAL"), ("iterations", "INTEGER")]
PROGRESS_COLUMNS = [("best cost", "REAL"), ("iterations", "INTEGER"), ("time", "REAL")]


def true_start_path(problem, states: np.ndarray) -> np.ndarray:
    """The path beginning at the problem's true start state (velocity included): planners start
    there; a path that does not gets the true start prepended (logged)."""
    states = np.asarray(states, float)
    if not np.allclose(states[0], problem.start, rtol=0.0, atol=1e-12):
        log.warning("a path starts at %s, not at the true start %s: prepending it", states[0].tolist(),
                    problem.start.tolist())
        states = np.vstack([problem.start, states])
    return states


def postprocess_records(problem, keepouts, records, seed: int, smoother: str, reference: str = "path",
                        refine: bool = False) -> None:
    """Post-process every exact run of ``records`` on ``problem`` (the planner's view of the scene:
    its checker guides the shortcuts) and fly-check it against ``keepouts`` (the true ones); fills
    ``record.post`` and ``record.flown`` (the re-timed closed loop, full robot state); ``refine``:
    then LQ-refine each kept flight (:mod:`..planning.refine`), the same for every planner."""
    from ..planning.postprocess import PostprocessOptions, holds_at_goal, postprocess

    options = PostprocessOptions(smoother=smoother, reference=reference, refine=refine)
    for r in records:
        if not r.exact or r.states is None or len(r.states) < 2:
            continue
        try:
            out = postprocess(problem, true_start_path(problem, r.states), rng=np.random.default_rng(seed + r.run),
                              options=options, trajectory=r.trajectory)
        except Exception as exc:  # noqa: BLE001 - one bad path must not lose the table
            log.error("post-processing %s run %d failed: %s", r.planner, r.run, exc)
            r.post = {"error": repr(exc), "flown_success": False}
            continue
        post = {k: v for k, v in out.summary().items() if k != "smoothing"}
        post["smoothing_length_gain"] = out.smoothing.length_gain
        clearance = flown_clearance(out.retiming.trajectory, keepouts)
        # a flight that reaches the goal but is then hit while holding there by a true (moving)
        # keep-out is a collision, not a success (the post-processing rule's own criterion)
        held = holds_at_goal(out.retiming.trajectory, keepouts)
        post.update(flown_min_clearance=clearance, flown_collision=bool(clearance < 0.0 or not held),
                    flown_success=bool(out.retiming.reached and clearance >= 0.0 and held))
        r.post, r.flown = post, out.retiming.trajectory


def run_attributes(record) -> dict:
    """The run's row of :data:`RUN_ATTRIBUTES` (+ :data:`OURS_RUN_ATTRIBUTES`) for the log."""
    p = record.post
    row = {"flown success": bool(p.get("flown_success", False)),
           "flown collision": p.get("flown_collision"), "flown lqr cost": p.get("lqr_cost"),
           "flown control effort": p.get("control_effort"), "flown duration": p.get("retimed_duration"),
           "settling time": p.get("settling_time"), "flown min clearance": p.get("flown_min_clearance"),
           "retimed reached": p.get("retimed_reached"), "postprocess seconds": p.get("postprocess_seconds"),
           "flown lqr cost unrefined": p.get("unrefined_lqr_cost")}
    row.update({"best cost": record.final.get("best_cost"), "iterations": record.final.get("iterations")})
    return row


def annotate_log(path: Path, records) -> Path:
    """Write the runs' flown figures (and LQR-RRT*'s progress, best cost, settings) into the OMPL
    log ``path`` (its planner blocks matched by name, runs by order)."""
    doc = arena_log.read_log(path)
    by_planner: dict[str, list] = {}
    for r in records:
        by_planner.setdefault(r.planner, []).append(r)
    for block in doc.planners:
        name = config_name(block.name)
        runs = sorted(by_planner.get(name, []), key=lambda r: r.run)
        if len(runs) != len(block.runs):
            log.warning("%s: %d records for %d logged runs of %s: not annotated", path, len(runs), len(block.runs), name)
            continue
        ours = any(r.progress is not None for r in runs)
        columns = RUN_ATTRIBUTES + (OURS_RUN_ATTRIBUTES if ours else [])
        arena_log.add_run_attributes(block, columns, [run_attributes(r) for r in runs])
        if ours and not block.progress_properties:
            arena_log.add_progress(block, PROGRESS_COLUMNS, [r.progress or [] for r in runs])
        if runs and runs[0].settings:
            arena_log.add_settings(block, runs[0].settings)
    return arena_log.write_log(doc, path)
