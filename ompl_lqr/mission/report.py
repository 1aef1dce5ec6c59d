"""The mission's written outputs: the per-leg summary table (Markdown and CSV), the trajectory
index, and ``report.md`` that puts the figures and the table together.

Trajectory index (``index.json``): ``{"format": "ompl-lqr trajectory index v1", "legs": [...]}``,
one entry per finished leg with ``name``, ``index``, ``part``, ``kind``, ``t0`` (start on the
mission clock [s]), ``duration`` and ``trajectories``: ``{kind: path}`` for the kinds written
(``planned``, ``smoothed``, ``retimed``, ``flown``; paths relative to the output folder, each a
:class:`~ompl_lqr.trajectory.Trajectory` ``.npz``, all with the robot's full state: the file
convention of :mod:`ompl_lqr.trajectory`). Smoothed paths are untimed (t = 0, 1, 2, ...), so are
planned ones except LQR-RRT*'s (its LQR steering, timed); re-timed and flown ones are in seconds from
the leg's start.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..atomic import write_text

INDEX_FORMAT = "ompl-lqr trajectory index v1"
TRAJECTORY_KINDS = ("planned", "smoothed", "retimed", "flown")

# (header, function of a leg dict -> value, format)
COLUMNS = [
    ("leg", lambda d: d["index"], "{}"),
    ("part", lambda d: d["part"], "{}"),
    ("kind", lambda d: d["kind"], "{}"),
    ("status", lambda d: d["status"], "{}"),
    ("plan time [s]", lambda d: d["planning"].get("planning_time_s"), "{:.2f}"),
    ("tree size", lambda d: d["planning"].get("tree_size"), "{}"),
    ("LQR cost", lambda d: d["planning"].get("lqr_cost"), "{:.4g}"),
    ("smoothing gain [%]", lambda d: _percent(d["planning"].get("smoothing_gain")), "{:.1f}"),
    ("settling [s]", lambda d: d["planning"].get("settling_time_s"), "{:.2f}"),
    ("MPC mean [ms]", lambda d: _solve(d, "mean"), "{:.2f}"),
    ("MPC p95 [ms]", lambda d: _solve(d, "p95"), "{:.2f}"),
    ("MPC max [ms]", lambda d: _solve(d, "max"), "{:.2f}"),
    ("deadline misses", lambda d: _realtime(d).get("misses"), "{}"),
    ("compute p99 [ms]", lambda d: (_realtime(d).get("compute_ms") or {}).get("p99"), "{:.1f}"),
    ("compute max [ms]", lambda d: (_realtime(d).get("compute_ms") or {}).get("max"), "{:.1f}"),
    ("min clearance [m]", lambda d: d["clearance"].get("min_clearance_m"), "{:.3f}"),
    ("base [m]", lambda d: d["clearance"].get("base_m"), "{:.3f}"),
    ("arm [m]", lambda d: d["clearance"].get("arm_m"), "{:.3f}"),
    ("carried part [m]", lambda d: d["clearance"].get("part_m"), "{:.3f}"),
    ("closest", lambda d: _closest(d["clearance"]), "{}"),
    ("clear", lambda d: _yes(d["clearance"].get("clear")), "{}"),
    ("placement error [m]", lambda d: d.get("placement_error_m") if d.get("placement_error_m") is not None
     else d.get("grasp_error_m"), "{:.4f}"),
    ("flown [s]", lambda d: d["duration"], "{:.1f}"),
    ("wall [s]", lambda d: d["wall_time_s"], "{:.1f}"),
]


def _budget(planner) -> str:
    if planner.iterations_per_leg is None:
        return f"{planner.time_per_leg:g} s"
    return f"{planner.iterations_per_leg} iterations, at most {planner.time_per_leg:g} s"


def _percent(gain):
    return None if gain is None else 100.0 * gain


def _solve(d, key):
    return (d["tracking"].get("solve_time_ms") or {}).get(key)


def _realtime(d) -> dict:
    return d["tracking"].get("realtime") or {}


def _closest(clearance: dict):
    """``body/keep-out`` of the leg's minimum clearance (``printer`` alone for an old base-only check)."""
    body, name = clearance.get("closest_body"), clearance.get("closest_keepout")
    return None if name is None else (f"{body}/{name}" if body else name)


def _yes(flag):
    return None if flag is None else ("yes" if flag else "NO")


def table_rows(legs: list[dict]) -> list[list[str]]:
    rows = []
    for d in legs:
        row = []
        for _, get, fmt in COLUMNS:
            try:
                value = get(d)
            except (KeyError, TypeError):
                value = None
            row.append("-" if value is None or (isinstance(value, float) and not np.isfinite(value))
                       else fmt.format(value))
        rows.append(row)
    return rows


def markdown_table(legs: list[dict]) -> str:
    head = [c[0] for c in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in table_rows(legs)]
    return "\n".join(lines) + "\n"


def csv_table(legs: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow([c[0] for c in COLUMNS])
    writer.writerows(table_rows(legs))
    return buf.getvalue()


def trajectory_index(result) -> dict:
    entries = []
    for leg in result.legs:
        trajs = {k: v for k, v in leg.files.items() if k in TRAJECTORY_KINDS}
        if trajs:
            entries.append({"name": leg.name, "index": leg.index, "part": leg.part, "kind": leg.kind,
                            "status": leg.status, "t0": leg.t0, "duration": leg.duration, "trajectories": trajs})
    return {"format": INDEX_FORMAT, "scenario": result.scenario.name,
            "doc": "see ompl_lqr/mission/report.py (module docstring)", "legs": entries}


def write_summary(result, out_dir: str | Path) -> None:
    """``summary.md`` and ``summary.csv``: one row per leg (finished or failed)."""
    out_dir = Path(out_dir)
    legs = [leg.as_dict() for leg in result.legs if leg.status != "pending"]
    write_text(out_dir / "summary.md", markdown_table(legs))
    write_text(out_dir / "summary.csv", csv_table(legs))


def write_report(result, out_dir: str | Path, figures: dict[str, str], replay: str | None) -> Path:
    """``report.md``: outcome, checks, the table, the figures (paths relative to ``out_dir``)."""
    out_dir = Path(out_dir)
    sc = result.scenario
    legs = [leg.as_dict() for leg in result.legs if leg.status != "pending"]
    tol = sc.checks.placement_tolerance
    lines = [f"# Assembly mission `{sc.name}`", "",
             f"{sc.description}", "",
             f"- status: **{result.status}**" + (f" ({result.reason})" if result.reason else ""),
             f"- parts placed: {result.parts_placed} of {len(result.tasks)}",
             f"- planner `{sc.planner.name}` ({_budget(sc.planner)} per leg), controller "
             f"`{sc.controller.name}` (dt {sc.controller.dt:g} s, horizon {sc.controller.horizon}), robot `{sc.robot}`",
             f"- mission time (simulated): {result.timeline.end_time:.1f} s; wall time: {result.wall_time_s:.1f} s",
             ""]
    lines += ["## Checks", "",
              "Clearance: every flown trajectory is re-sampled so that no checked point moves more than "
              f"{sc.checks.clearance_step:g} m between samples, and checked against every keep-out active during its "
              "leg (the printer cube and each part placed before it; part ellipsoids scaled by the safety factor "
              f"{sc.safety_factor:g}). Three bodies, reported separately: the **base** as the planners' ball of "
              f"{sc.robot_radius:g} m about its centre; the **arm** links by their URDF collision shapes (exact FCL "
              "distance to the cube, a conservative sphere cover against the parts); the **carried part** (printer "
              "to site) by its bounding sphere at the end-effector. The minimum of each must be positive. "
              f"The legs are planned with a {sc.robot_radius + sc.planning_margin:g} m ball, and with the carried "
              f"part kept {sc.planning_margin:g} m clear of the placed parts (`planning_margin`, "
              "ompl_lqr/mission/margins.py).", "",
              f"Placement: the end-effector at release must be within {tol:g} m of the part's target "
              f"(and within {tol:g} m of the waiting part when grasping).", ""]
    for d in legs:
        c = d["clearance"]
        clear = ("clear" if c.get("clear") else "**TOUCHES A KEEP-OUT**") if c else "not flown"
        extra = ""
        if d.get("placement_error_m") is not None:
            ok = "ok" if d["placement_error_m"] <= tol else "**out of tolerance**"
            extra = f"; placement error {d['placement_error_m']:.4f} m ({ok})"
        elif d.get("grasp_error_m") is not None:
            extra = f"; grasp error {d['grasp_error_m']:.4f} m"
        minimum = c.get("min_clearance_m")
        bodies = ", ".join(f"{b} {c[f'{b}_m']:.3f}" for b in ("base", "arm", "part") if c.get(f"{b}_m") is not None)
        mtext = (f"min clearance {minimum:.3f} m ({c.get('closest_body') or 'base'} to `{c.get('closest_keepout')}`; "
                 f"{bodies})" if minimum is not None else "no keep-out")
        status = "" if d["status"] == "ok" else f" — **{d['status']}: {d['reason']}**"
        lines.append(f"- leg {d['index']} ({d['kind']}, part {d['part']}): {clear}, {mtext}{extra}{status}")
    lines += realtime_section(result) + faults_section(result) + replans_section(result)
    lines += ["", "## Per-leg summary", "", markdown_table(legs), "",
              "Planning columns are for the planned legs; the MPC columns are the controller's solve times per "
              "step. Trajectories of every leg: `index.json` (planned, smoothed, re-timed, flown `.npz`).", ""]
    if replay:
        lines += ["## 3D replay", "", f"[{replay}]({replay}) — one self-contained HTML file (opens offline): "
                  "robot, parts, printer, planned and flown paths, a time slider.", ""]
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures.items():
            lines += [f"### {caption}", "", f"![{caption}]({path})", ""]
    return write_text(out_dir / "report.md", "\n".join(lines))


def realtime_section(result) -> list[str]:
    """Deadline misses and computation times of the run, and whether it repeats bit for bit."""
    rt, rep = result.realtime(), result.reproducible()
    cm = rt["compute_ms"]
    fmt = (lambda v: "-" if v is None else f"{v:.1f} ms")
    lines = ["", "## Real time", "",
             f"Computation delay: {rt['delay']}; deadline {rt['deadline_ms']} ms (the control period). Deadline misses: "
             f"**{rt['misses']}** over {rt['steps']} control steps ({rt['cpu_misses']} of them with the CPU time alone "
             "over the deadline: any other waited for the CPU on a shared machine)"
             + (f" (legs {', '.join(rt['legs_with_misses'])})" if rt["legs_with_misses"] else "")
             + f"; computation time p99 {fmt(cm['p99'])}, max {fmt(cm['max'])} (CPU time p99 "
             f"{fmt(rt['cpu_ms']['p99'])}, max {fmt(rt['cpu_ms']['max'])}); steps where a solver's wall-clock "
             f"guard bound: {rt['time_guard_steps']}.",
             "",
             "Bit-reproducible: " + ("**yes** (iteration budgets, a fixed computation delay, no guard bound)"
                                     if rep["all"] else
                                     f"**no** (planning: {'yes' if rep['planning'] else 'no: a wall-clock budget bound'}; "
                                     f"control: {'yes' if rep['control'] else 'no: a solver guard bound, or the measured delay'})")]
    return lines


def faults_section(result) -> list[str]:
    """The injected faults (when the scenario has any) and how often each touched a step."""
    sc = result.scenario
    if sc.faults is None:
        return []
    counts: dict[str, int] = {}
    for leg in result.legs:
        for flag, n in (leg.tracking.get("flag_counts") or {}).items():
            if flag.startswith("injected_") or flag in ("actuator_degraded", "deadline_miss", "shifted_plan", "lqr",
                                                        "previous_plan", "lqr_gain", "simulator_fallback"):
                counts[flag] = counts.get(flag, 0) + n
    doc = {k: v for k, v in sc.faults.model_dump(mode="json").items() if v not in (None, [], {})}
    return ["", "## Injected faults", "", f"`faults:` {doc}", "",
            "Steps touched (flags over all legs): " + (", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none")]


def replans_section(result) -> list[str]:
    """Each scenario event during the flight: whether the reference was still free, and each
    replanning attempt (predicted start, budget, planner wall time, success)."""
    records = result.replans()
    if not result.scenario.events:
        return []
    lines = ["", "## Events and replanning", "",
             f"{len(result.scenario.events)} scenario event(s), {len(result.events)} applied; replanning budget "
             f"{result.scenario.replanning.budget:g} s of mission time and {result.scenario.replanning.iterations} "
             "planner iterations per attempt (ompl_lqr/mission/replanning.py). The planner wall time is this "
             "machine's; the mission clock gives it the budget.", ""]
    for r in records:
        head = f"- t = {r['time_s']:.1f} s, leg {r['leg']}: {r['kind']} of `{r['keepout']}` — "
        if not r.get("replanned"):
            lines.append(head + ("**replanning failed**: " if r.get("success") is False else "") + r["reason"])
            continue
        lines.append(head + f"{r['reason']}; spliced at t = {r['splice_time_s']:.1f} s"
                     + (" after a stop (hover fallback)" if r.get("fallback") else ""))
        for a in r["attempts"]:
            what = (f"planner {a['planner_seconds']:.2f} s wall, {a['planner_iterations']} iterations: success"
                    if a.get("success") else f"failed ({a.get('reason', '')})")
            budget = f"{a['budget_s']:g} s" + (f", {a['iterations']} iterations" if a["iterations"] else ", the leg's budget")
            lines.append(f"  - attempt {a['attempt']} ({a['mode']}) from t = {a['start_time_s']:.1f} s, predicted start "
                         f"{a['predicted_start']} at {a['predicted_speed_m_s']:.3f} m/s, budget {budget}: {what}")
    return lines


# ---------------------------------------------------------------------------- figures and replay
FIGURES = {
    "fig5": "Fig. 5: LQR-RRT* (blue) vs smoothed (red), base translation and attitude",
    "fig6": "Fig. 6: LQR re-timed (green) vs smoothed reference (red), with settling time",
    "fig7": "Fig. 7: base and manipulator states over the mission, reference (dashed) vs flown",
    "fig8": "Fig. 8: trajectory snapshots of the assembly",
}


def showcase_leg(result):
    """The leg the paper's Figs. 5-6 show: the first finished printer -> site leg (else any planned leg)."""
    planned = [leg for leg in result.legs if leg.name in result.trajectories and "smoothed" in result.trajectories[leg.name]]
    for leg in planned:
        if leg.kind == "to_place":
            return leg
    return planned[0] if planned else None


def concatenate(pieces) -> "Trajectory | None":
    """Trajectories shifted by their mission start times ``(t0, traj)`` into one (overlaps dropped)."""
    from ..trajectory import Trajectory

    ts, xs, us = [], [], []
    last = -np.inf
    for t0, traj in pieces:
        t = t0 + traj.t - traj.t[0]
        keep = t > last + 1e-9
        if keep.any():
            ts.append(t[keep])
            xs.append(traj.x[keep])
            us.append(traj.u[keep])
            last = ts[-1][-1]
    if not ts:
        return None
    return Trajectory(np.concatenate(ts), np.vstack(xs), np.vstack(us), {"kind": "flown"})


def write_figures(result, robot, out_dir: str | Path) -> dict[str, str]:
    """Figs. 5-8 as PNG files under ``figures/``; returns caption -> path relative to ``out_dir``."""
    from ..viz.control_plots import plot_tracking
    from ..viz.mission_plots import plot_snapshots
    from ..viz.planning_plots import plot_path_vs_smoothed, plot_retimed_vs_smoothed

    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    made: dict[str, str] = {}
    leg = showcase_leg(result)
    if leg is not None:
        trajs = result.trajectories[leg.name]
        title = f"leg {leg.name}"
        made[FIGURES["fig5"]] = plot_path_vs_smoothed(trajs["planned"].x, trajs["smoothed"].x,
                                                      fig_dir / "fig5_lqr_rrtstar_vs_smoothed.png", title=title)
        if leg.name in result.waypoints:
            times, wps = result.waypoints[leg.name]
            retimed = trajs["retimed"]
            made[FIGURES["fig6"]] = plot_retimed_vs_smoothed(
                retimed.t, retimed.x, times, wps, leg.planning.get("settling_time_s", float("nan")),
                fig_dir / "fig6_lqr_vs_smoothed.png", title=title)
    flown = concatenate([(t0, traj) for t0, traj, *_ in result.timeline.legs])
    reference = concatenate([(leg.t0, result.trajectories[leg.name]["retimed"]) for leg in result.legs
                             if leg.name in result.trajectories and "retimed" in result.trajectories[leg.name]])
    if flown is not None and reference is not None:
        if reference.x.shape[1] == flown.x.shape[1]:
            made[FIGURES["fig7"]] = plot_tracking(
                flown, reference, fig_dir / "fig7_controller_states.png", robot.layout,
                title=f"{result.scenario.controller.name}: reference (dashed) vs flown (solid), whole mission")
    if result.timeline.legs:
        plans = {leg.index: result.trajectories[leg.name]["smoothed"] for leg in result.legs
                 if leg.name in result.trajectories and "smoothed" in result.trajectories[leg.name]}
        made[FIGURES["fig8"]] = plot_snapshots(result.timeline, robot, result.scenario,
                                               fig_dir / "fig8_snapshots.png", plans=plans)
    return {caption: str(Path(p).relative_to(out_dir)) for caption, p in made.items()}


def write_outputs(result, robot, out_dir: str | Path, *, replay_step: float = 0.5) -> dict:
    """Figures, the HTML replay and report.md for a finished (or stopped) mission."""
    from ..viz.replay import build_payload, write_replay

    out_dir = Path(out_dir)
    figures = write_figures(result, robot, out_dir)
    replay = None
    if result.timeline.legs:
        payload = build_payload(result.timeline, robot, result.scenario, result.trajectories, frame_step=replay_step,
                                replans=result.replans(), keepouts=event_keepouts(result))
        write_replay(out_dir / "replay.html", payload, title=f"ompl-lqr assembly replay: {result.scenario.name}")
        replay = "replay.html"
    report = write_report(result, out_dir, figures, replay)
    return {"figures": figures, "replay": replay, "report": str(report.relative_to(out_dir))}


def event_keepouts(result):
    """(EllipsoidSet on the mission clock, appear times) of the keep-outs the scenario's events
    made, with their drifts, replayed from the run's event log (for the replay). A placed part that
    drifts is in it too (``part_<i>``, from its release, where it was placed): the replay moves it."""
    from ..scene import EllipsoidSet, KeepOuts
    from .events import apply_event

    keep, since = KeepOuts.build(EllipsoidSet.empty()), {}
    for entry in result.events:
        event = result.scenario.events[entry["event"]]
        name = event.keepout.name
        if event.kind == "appear":
            since[name] = entry["time_s"]
        elif name not in since and name.startswith("part_"):
            part = result.timeline.parts[int(name.split("_")[1])]
            keep = keep.with_part(part.placed_at, result.scenario.part.matrix(), name=name)
            since[name] = part.released_at
        keep = apply_event(keep, event, entry["time_s"], entry["event"])
    return keep.physical, [since[n] for n in keep.physical.names]
