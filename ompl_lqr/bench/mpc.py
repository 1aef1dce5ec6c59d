"""``bench-mpc``: every tracking controller on one fixed closed-loop run, one table.

The run (deterministic, no planner involved): the Astrobee + arm flies a minimum-jerk reference over
``duration`` (20 s) along p(s) = (3 s, 0.8 sin(pi s), 0.3 s) with a slow yaw turn, past five
ellipsoidal keep-outs placed so that the reference itself grazes four of them (the controllers have
to bend the path) and nearly touches the fifth. The arm is commanded to the grasp set-point
(pi/4 rad per joint) from 0, tracked in the same problem (paper, 'Nonlinear MPC using PANOC').
The feed-forward inputs of the reference come from the robot's inverse dynamics, and the flight
starts off the reference (10 cm, 3 deg, 0.1 rad joint offsets). The plant is the pinocchio model
integrated with 10 RK4 sub-steps per 0.1 s control step.

Per controller: per-step time of ``controller.step`` (median, mean, p95, max) [ms], iterations,
worst NLP/QP constraint violation the controller reported, minimum keep-out margin of the flown
plant states ((p-c)'P(p-c) - 1 >= 0 is free), steps inside a keep-out, RMS / max position error and
RMS joint error against the reference, and how many steps were not "ok".

Real time (:mod:`ompl_lqr.control.realtime`, the default): each input reaches the plant one control
step after the measurement it was computed from (a fixed latency: the run does not depend on the
machine's load), every controller is delay-compensated (it predicts the state at the time its input
lands) and gets its time budget (deterministic iteration caps + a wall-clock guard of half the
deadline); the deadline is the 100 ms period and the table counts deadline misses (steps whose
``controller.step`` took longer), their computation-time p99 and max, and the steps where the
wall-clock guard bound. ``delay=None, budgets=False`` gives the old instant-input, unbudgeted run.
The ipopt baseline (:data:`OFFLINE`) is always flown that way: it cannot meet the deadline.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_json, write_text
from ..control.nmpc_solvers import merge_options
from ..control.realtime import ComputationDelay
from ..errors import InputError
from ..trajectory import Trajectory

log = logging.getLogger(__name__)

# (label, registry name, settings): the ipopt single-shooting baseline first
CONTROLLERS = {
    "ipopt-ss": ("nmpc-ipopt", {"compiled": False}),
    "panoc-ss": ("nmpc", {}),
    "sqp-hpipm-ms": ("nmpc-ms", {}),
    "rti": ("nmpc-rti", {}),
    "ltv-mpc": ("ltv-mpc", {}),
    "lqr": ("lqr", {}),
}
# the offline baseline: flown without the real-time model (instant inputs, no budget; its misses
# are still counted): one ipopt iteration on the interpreted problem takes longer than the 100 ms period
OFFLINE = ("ipopt-ss",)
DESCRIPTIONS = {
    "ipopt-ss": "CasADi + ipopt, single shooting, exact Hessian, interpreted model (offline baseline: no real-time model)",
    "panoc-ss": "PANOC + ALM (alpaqa package, compiled problem, scaled inputs), single shooting (the paper's)",
    "sqp-hpipm-ms": "sqpmethod + HPIPM, multiple shooting, Gauss-Newton",
    "rti": "real-time iteration (1 linearisation + 1 HPIPM QP per step)",
    "ltv-mpc": "linear time-varying MPC, OSQP, soft (L1) linearised keep-outs",
    "lqr": "time-varying LQR tracking: unconstrained (no keep-outs), its violations reported as flown",
}

DT = 0.1
DURATION = 20.0
REALTIME = ComputationDelay()      # one control step late (fixed: reproducible)
GRASP = np.pi / 4
# (centre, semi-axes) on the base position: the reference grazes the first four (min of
# (p-c)'P(p-c) along it 0.85-0.90) and passes the fifth at 1.10.
OBSTACLES = (
    ((0.642, 0.162, 0.064), (0.30, 0.30, 0.30)),
    ((1.201, 1.035, 0.120), (0.35, 0.25, 0.30)),
    ((1.648, 0.790, 0.397), (0.30, 0.30, 0.25)),
    ((2.247, 0.231, 0.225), (0.30, 0.30, 0.30)),
    ((2.752, 0.521, 0.275), (0.30, 0.25, 0.40)),
)
START_OFFSET = {"position": (0.10, -0.05, 0.05), "attitude": (0.05, -0.05, 0.1), "joints": (0.1, -0.1)}


def keepouts():
    """The five ellipsoids of the run (an :class:`~ompl_lqr.scene.ellipsoid.EllipsoidSet`)."""
    from ..scene.ellipsoid import EllipsoidSet

    centers = np.array([c for c, _ in OBSTACLES])
    axes = np.array([a for _, a in OBSTACLES])
    return EllipsoidSet.from_semi_axes(centers, axes, names=tuple(f"part_{i}" for i in range(len(OBSTACLES))))


def reference(robot, duration: float = DURATION, dt: float = 0.05, joint_setpoint: float = GRASP) -> Trajectory:
    """The re-timed reference (kind "retimed"): min-jerk timing s(t) of the base path, the arm at
    ``joint_setpoint``, inputs from the inverse dynamics (:func:`~.control.reference.inputs_for_motion`)."""
    from ..control.reference import inputs_for_motion

    lay = robot.layout
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    tau = np.clip(t / duration, 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    c, sn = np.cos(np.pi * s), np.sin(np.pi * s)
    # base coordinates q(s) and the derivatives dq/ds, d2q/ds2
    q = np.column_stack([3 * s, 0.8 * sn, 0.3 * s, 0.15 * sn, 0 * s, np.pi / 4 * s])
    dq = np.column_stack([3 + 0 * s, 0.8 * np.pi * c, 0.3 + 0 * s, 0.15 * np.pi * c, 0 * s, np.pi / 4 + 0 * s])
    ddq = np.column_stack([0 * s, -0.8 * np.pi**2 * sn, 0 * s, -0.15 * np.pi**2 * sn, 0 * s, 0 * s])
    n = t.size
    xs = np.zeros((n, robot.nx))
    xd = np.zeros((n, robot.nx))
    base = np.r_[np.arange(0, 6)]
    coords, rates = np.arange(lay.n_coords), np.arange(lay.n_coords, robot.nx)
    xs[:, coords[base]] = q
    xs[:, lay.joints] = joint_setpoint
    xs[:, rates[base]] = dq * ds[:, None]
    xd[:, coords] = xs[:, rates]
    xd[:, rates[base]] = ddq * ds[:, None] ** 2 + dq * dds[:, None]
    us = inputs_for_motion(robot, xs, xd, tol=1e-5)
    meta = {"kind": "retimed", "source": "bench-mpc reference", "robot": robot.name,
            "state_names": lay.state_names(), "input_names": lay.input_names()}
    return Trajectory(t, xs, us, meta)


def start_state(robot, ref: Trajectory) -> np.ndarray:
    lay = robot.layout
    x0 = ref.x[0].copy()
    x0[lay.position] += START_OFFSET["position"]
    x0[lay.attitude] += START_OFFSET["attitude"]
    x0[lay.joints] = np.array(START_OFFSET["joints"])    # the arm starts near 0, commanded to the grasp
    return x0


@dataclass
class BenchResult:
    label: str
    controller: str
    description: str
    build_s: float
    summary: dict

    def row(self) -> dict:
        s = self.summary
        st = s["solve_time_ms"]
        return {"label": self.label, "controller": self.controller, "description": self.description,
                "build_s": round(self.build_s, 3),
                "median_ms": st["median"], "mean_ms": st["mean"], "p95_ms": st["p95"], "max_ms": st["max"],
                "iterations_mean": s["iterations"]["mean"], "iterations_max": s["iterations"]["max"],
                "worst_violation": s.get("worst_violation", float("nan")),
                "min_keepout_margin": s["min_keepout_margin"],
                "keepout_violated_steps": s["keepout_violated_steps"],
                "rms_position_error_m": s["position_error_m"]["rms"],
                "max_position_error_m": s["position_error_m"]["max"],
                "rms_joint_error_rad": s.get("rms_joint_error_rad", float("nan")),
                "not_ok_steps": sum(v for k, v in s["status_counts"].items() if k != "ok"),
                "deadline_misses": s["realtime"]["misses"], "compute_p99_ms": s["realtime"]["compute_ms"]["p99"],
                "compute_max_ms": s["realtime"]["compute_ms"]["max"],
                "cpu_misses": s["realtime"].get("cpu_misses"), "cpu_max_ms": (s["realtime"].get("cpu_ms") or {}).get("max"),
                "time_guard_steps": s["realtime"]["time_guard_steps"], "delay": s["realtime"]["delay"],
                "offline": self.label in OFFLINE,
                "reproducible": s["realtime"]["reproducible"],
                "status_counts": s["status_counts"], "flag_counts": s["flag_counts"]}


def run_one(label: str, robot, ref: Trajectory, keep, steps: int, substeps: int = 10,
            settings: dict | None = None, delay=REALTIME, budgets: bool = True) -> BenchResult:
    """Build controller ``label`` (a key of :data:`CONTROLLERS`) and fly ``steps`` steps; ``delay``
    (a ComputationDelay, None: instant inputs) and ``budgets`` (real-time iteration caps and guard)
    as in the module doc."""
    from ..control import make_controller
    from ..control.realtime import compensated, realtime_settings
    from ..control.simulator import simulate

    if label not in CONTROLLERS:
        raise InputError("controllers", label, f"expected some of {', '.join(CONTROLLERS)}")
    name, base = CONTROLLERS[label]
    if label in OFFLINE:
        delay, budgets = None, False
    budget = realtime_settings(name, DT) if budgets else {}
    opts = merge_options(merge_options(budget, {"dt": DT, "keepouts": keep, **base}), settings or {})
    if name == "lqr":
        opts.pop("keepouts")
    start = time.perf_counter()
    ctrl = make_controller(name, robot, **opts)
    ctrl.reset(ref, start_state(robot, ref))     # builds the solver (the simulator resets again: cached)
    build = time.perf_counter() - start
    ctrl = compensated(ctrl, robot, delay, DT)
    log.info("bench-mpc: %s built in %.1f s, flying %d steps", label, build, steps)
    sim = simulate(robot, ctrl, ref, start_state(robot, ref), duration=steps * DT, dt=DT, substeps=substeps,
                   keepouts=keep, delay=delay)
    summary = sim.summary()
    viol = sim.constraints.get("violation")
    summary["worst_violation"] = float(np.nanmax(viol)) if viol is not None and np.any(np.isfinite(viol)) else float("nan")
    joints = robot.layout.joints
    summary["rms_joint_error_rad"] = float(np.sqrt(np.mean((sim.x[:, joints] - sim.x_reference[:, joints]) ** 2)))
    return BenchResult(label, name, DESCRIPTIONS[label], build, summary)


def run_benchmark(robot, labels=None, steps: int = 200, settings: dict | None = None, delay=REALTIME,
                  budgets: bool = True) -> list[BenchResult]:
    """Every controller in ``labels`` (default all of :data:`CONTROLLERS`) on the same run.
    ``settings``: per-label extra controller settings; ``delay``, ``budgets``: :func:`run_one`."""
    labels = list(labels or CONTROLLERS)
    if int(steps) < 1:
        raise InputError("steps", steps, "need at least one step")
    if steps * DT > DURATION + 1e-9:
        raise InputError("steps", steps, f"the reference lasts {DURATION:g} s = {int(DURATION / DT)} steps")
    ref, keep = reference(robot), keepouts()
    return [run_one(label, robot, ref, keep, int(steps), settings=(settings or {}).get(label), delay=delay,
                    budgets=budgets) for label in labels]


def markdown_table(results: list[BenchResult], steps: int) -> str:
    head = ("| controller | median ms | mean | p95 | max | iterations mean/max | worst violation | "
            "min keep-out margin | steps inside | RMS pos. error m | max pos. error m | RMS joint error rad | "
            "steps not ok | deadline misses | compute p99 ms | compute max ms | guard bound |")
    lines = [head, "|" + "---|" * 17]
    for r in results:
        x = r.row()
        lines.append(f"| {x['label']} (`{x['controller']}`) | {x['median_ms']:.2f} | {x['mean_ms']:.2f} | "
                     f"{x['p95_ms']:.2f} | {x['max_ms']:.2f} | {x['iterations_mean']:.1f}/{x['iterations_max']:.0f} | "
                     f"{_sci(x['worst_violation'])} | {x['min_keepout_margin']:.4f} | {x['keepout_violated_steps']} | "
                     f"{x['rms_position_error_m']:.4f} | {x['max_position_error_m']:.4f} | "
                     f"{x['rms_joint_error_rad']:.4f} | {x['not_ok_steps']} | {x['deadline_misses']} "
                     f"({x['cpu_misses']}) | "
                     f"{x['compute_p99_ms']:.2f} | {x['compute_max_ms']:.2f} | {x['time_guard_steps']} |")
    lines.append("")
    online = [r.row()["delay"] for r in results if r.label not in OFFLINE]
    lines.append(f"{steps} closed-loop steps of {DT:g} s; times are whole `controller.step` calls; deadline "
                 f"{DT * 1e3:g} ms (misses on the wall clock; in brackets: steps whose CPU time alone exceeded it); "
                 f"computation delay: {online[0] if online else 'none'}"
                 + (" (the offline baseline: none)" if len(online) < len(results) else "") + ".")
    lines += [f"- {r.label}: {r.description}" for r in results]
    return "\n".join(lines) + "\n"


def _sci(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v:.1e}"


def write_results(results: list[BenchResult], out: str | Path, steps: int, command: str = "") -> dict[str, Path]:
    """``bench-mpc.md`` and ``bench-mpc.json`` in ``out``, each written atomically."""
    out = Path(out)
    table = markdown_table(results, steps)
    doc = {"steps": steps, "dt": DT, "command": command, "machine_cores": _cores(),
           "results": [r.row() for r in results]}
    paths = {"markdown": out / "bench-mpc.md", "json": out / "bench-mpc.json"}
    write_text(paths["markdown"], (f"`{command}`\n\n" if command else "") + table)
    write_json(paths["json"], json.loads(json.dumps(doc, default=float)))
    return paths


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 0)
