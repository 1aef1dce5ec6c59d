"""Closed-loop simulation: a controller flies a reference on the nonlinear plant.

The plant is any System (the pinocchio :class:`~ompl_lqr.model.robot.RobotModel` for the robot),
integrated with ``substeps`` RK4 steps per controller step (finer than the controller's model; the
so3 robot's RK4 runs in its exponential chart, R = C exp(phi) stays a rotation, and its
``wrap_state`` swaps in the shadow rotation vector after a step that left |phi| > 1.5 pi, and the
controller sees the state on its reference's branch, ``align_state``). Per
step the controller sees the (optionally noisy) state, returns an input, the input is saturated to
the actuator limits (optional) and a disturbance (generalised force in input coordinates, optional)
is added before it reaches the plant.

A controller that raises, returns a non-finite input or reports "failed" does not stop the run: the
step is flagged and the fallback input is used (``fallback``: a Controller, or by default the
reference input at that time, saturated). Everything lands in the :class:`SimulationLog`.

Real time (:mod:`.realtime`): the simulator measures each ``controller.step`` call; a call longer
than ``deadline`` (default: the control period) is a deadline miss (flag "deadline_miss", counted).
With ``delay`` (a :class:`~.realtime.ComputationDelay`) the input computed at t_k reaches the plant
at t_k + L; the previous one holds until then. A fixed latency keeps the flight independent of
timing (a miss is reported, the input still lands at t_k + L); with the measured delay a missed
step's input never lands: the next input of the last plan that was on time flies instead (an MPC's
``planned_inputs``; flag "previous_plan_input"), else the fallback's ("simulator_fallback").
``faults`` (a :class:`~.faults.FaultPlan`) adds actuator degradation, impulses and state noise,
each flagged on the steps it touches.
"""
from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..atomic import atomic_path, write_json
from ..validation import as_array
from ..model.discretize import rk4_step
from ..errors import InputError
from ..trajectory import Trajectory
from .base import Controller, InputBox, StepInfo
from .constraints import EllipsoidConstraints
from .faults import FaultPlan
from .realtime import ComputationDelay
from .reference import check_timed

log = logging.getLogger(__name__)


@dataclass
class SimulationLog:
    """Per-step record of a closed-loop run: states x[0..K], inputs u[0..K-1] (acting on the plant
    over most of [t_k, t_k+1), before the disturbance: one step late, the one held from the step
    before), commanded inputs (the controller's raw output at step k), solve times [s] (the
    controller's own), computation times [s] (the simulator's clock around each step call: what the
    deadline is checked against), iterations, statuses, flags, messages, named constraint margins
    (NaN where a step did not report one), the plant's true keep-out margin ``keepout_margin`` (min
    over obstacles of (p-c)'P(p-c) - 1 at x[k]) and the reference sampled at the same times."""

    controller: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_commanded: np.ndarray
    x_reference: np.ndarray
    solve_time: np.ndarray
    iterations: np.ndarray
    status: list
    flags: list
    messages: list
    constraints: dict
    keepout_margin: np.ndarray
    meta: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)   # named parts of the solve time per step [s]
    compute_time: np.ndarray | None = None        # wall time of each controller.step call [s]
    cpu_time: np.ndarray | None = None            # CPU time of this process during each call [s]

    @property
    def steps(self) -> int:
        return self.u.shape[0]

    def flagged_steps(self) -> np.ndarray:
        """Indices of steps whose status is not "ok"."""
        return np.array([k for k, s in enumerate(self.status) if s != "ok"], dtype=int)

    def tracking_error(self, index=slice(0, 3)) -> np.ndarray:
        """(K+1,) Euclidean error of the state entries ``index`` (the base position by default)."""
        return np.linalg.norm(self.x[:, index] - self.x_reference[:, index], axis=1)

    def summary(self) -> dict:
        """Scalars for reports: status counts, solve-time statistics [ms], tracking errors [m]."""
        st = self.solve_time * 1e3
        err = self.tracking_error()
        out = {
            "controller": self.controller,
            "steps": int(self.steps),
            "duration_s": float(self.t[-1] - self.t[0]) if self.t.size else 0.0,
            "status_counts": dict(Counter(self.status)),
            "flagged_steps": self.flagged_steps().tolist()[:50],
            "flag_counts": dict(Counter(f for fl in self.flags for f in fl)),
            "solve_time_ms": {"median": _stat(np.median, st), "mean": _stat(np.mean, st),
                              "p95": _stat(lambda a: np.percentile(a, 95), st),
                              "p99": _stat(lambda a: np.percentile(a, 99), st), "max": _stat(np.max, st)},
            "realtime": self.realtime(),
            "timings_ms": {k: {"median": _stat(np.median, v * 1e3), "p95": _stat(lambda a: np.percentile(a, 95), v * 1e3)}
                           for k, v in self.timings.items()},
            "iterations": {"mean": _stat(np.mean, self.iterations), "max": _stat(np.max, self.iterations)},
            "position_error_m": {"rms": _stat(lambda a: np.sqrt(np.mean(a**2)), err), "max": _stat(np.max, err),
                                 "final": float(err[-1]) if err.size else float("nan")},
            "min_keepout_margin": _stat(np.min, self.keepout_margin),
            "keepout_violated_steps": int(np.count_nonzero(self.keepout_margin < 0)),
            "max_abs_input": np.abs(self.u).max(axis=0).tolist() if self.u.size else [],
        }
        out.update({k: v for k, v in self.meta.items() if isinstance(v, (str, int, float, bool))})
        if self.meta.get("faults"):
            out["faults"] = self.meta["faults"]
        return out

    def realtime(self) -> dict:
        """Deadline misses and computation times (:func:`~.realtime.deadline_report`), the delay
        model, and whether the flight is bit-reproducible: it depended on no clock (a fixed or no
        delay, no solver guard bound; with the measured delay never)."""
        from .realtime import deadline_report

        compute = self.compute_time if self.compute_time is not None else self.solve_time
        rep = deadline_report(compute, self.meta.get("deadline"), self.flags, self.cpu_time)
        rep["delay"] = self.meta.get("delay", "none")
        rep["reproducible"] = bool(self.meta.get("delay_reproducible", True) and rep["time_guard_steps"] == 0)
        return rep

    def to_trajectory(self) -> Trajectory:
        """The flown trajectory (kind "flown"); the last input row repeats the last applied input."""
        u = np.vstack([self.u, self.u[-1:]]) if self.steps else np.zeros((1, self.u.shape[1]))
        meta = {**self.meta, "kind": "flown", "controller": self.controller}
        return Trajectory(self.t.copy(), self.x.copy(), u, meta)

    def save(self, directory: str | Path, stem: str = "flown") -> dict[str, Path]:
        """Write ``<stem>.npz`` (the flown Trajectory), ``<stem>_log.npz`` (every per-step array) and
        ``<stem>_summary.json``, each atomically."""
        directory = Path(directory)
        paths = {"trajectory": directory / f"{stem}.npz", "log": directory / f"{stem}_log.npz",
                 "summary": directory / f"{stem}_summary.json"}
        self.to_trajectory().save(paths["trajectory"])
        arrays = {"t": self.t, "x": self.x, "u": self.u, "u_commanded": self.u_commanded,
                  "x_reference": self.x_reference, "solve_time": self.solve_time, "iterations": self.iterations,
                  "status": np.array(self.status, dtype=str), "keepout_margin": self.keepout_margin,
                  "flags": np.array([",".join(f) for f in self.flags], dtype=str),
                  "messages": np.array(self.messages, dtype=str)}
        for name in ("compute_time", "cpu_time"):
            if getattr(self, name) is not None:
                arrays[name] = getattr(self, name)
        arrays.update({f"constraint_{k}": v for k, v in self.constraints.items()})
        arrays.update({f"timing_{k}": v for k, v in self.timings.items()})
        with atomic_path(paths["log"]) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        write_json(paths["summary"], self.summary())
        return paths

    @classmethod
    def load(cls, path: str | Path, controller: str = "unknown") -> "SimulationLog":
        """Read a ``*_log.npz`` written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as d:
            cons = {k[len("constraint_"):]: d[k] for k in d.files if k.startswith("constraint_")}
            timings = {k[len("timing_"):]: d[k] for k in d.files if k.startswith("timing_")}
            return cls(controller, d["t"], d["x"], d["u"], d["u_commanded"], d["x_reference"], d["solve_time"],
                       d["iterations"], d["status"].tolist(), [f.split(",") if f else [] for f in d["flags"].tolist()],
                       d["messages"].tolist(), cons, d["keepout_margin"], timings=timings,
                       compute_time=d["compute_time"] if "compute_time" in d.files else None,
                       cpu_time=d["cpu_time"] if "cpu_time" in d.files else None)


def _stat(fn, arr) -> float:
    arr = np.asarray(arr, dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(fn(arr)) if arr.size else None


class ReferenceFallback:
    """The default backup input: the reference's feed-forward input at time t."""

    name = "reference-feedforward"

    def __init__(self, reference: Trajectory):
        self.reference = reference

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.reference.input_at(t)


def simulate(plant, controller: Controller, reference: Trajectory, x0=None, *, duration: float | None = None,
             dt: float | None = None, substeps: int = 10, saturate: bool = True, limits=None,
             disturbance: Callable | np.ndarray | None = None, state_noise=None,
             rng: np.random.Generator | None = None, keepouts=None, fallback: Controller | None = None,
             progress: Callable[[int, int], None] | None = None, delay: ComputationDelay | None = None,
             deadline: float | None = None, faults: FaultPlan | None = None, u0=None) -> SimulationLog:
    """Fly ``reference`` with ``controller`` on ``plant``; see the module docstring.

    ``x0`` defaults to the reference's first state; ``duration`` to the reference's; ``dt`` to the
    controller's step. ``limits``: ActuatorLimits for saturation (default ``plant.limits``).
    ``disturbance``: a constant (nu,) generalised force or ``d(t, x) -> (nu,)``. ``state_noise``:
    standard deviations (scalar or (nx,)) of Gaussian noise on the state the controller sees, drawn
    from ``rng``. ``keepouts``: an EllipsoidSet (or EllipsoidConstraints) to log the true margins
    against. ``delay``: the computation-delay model (None: inputs act at once); ``deadline``: the
    step deadline [s] (default ``dt``); ``faults``: injected plant-side faults (the solver faults
    are the controller's: :meth:`FaultPlan.wrap`). ``u0``: the input the actuators hold before the
    first computed input lands (under a delay; default the reference's first input). A leg that
    starts from a hover passes zeros: a light arm (the real Astrobee's) spins up within one step
    under the re-timed reference's first input, which assumes a controller already acting.
    """
    check_timed(reference)
    nx, nu = plant.nx, plant.nu
    if reference.x.shape[1] != nx or reference.u.shape[1] != nu:
        raise InputError("reference", (reference.x.shape[1], reference.u.shape[1]),
                         f"needs {nx} states and {nu} inputs for this plant (see full_state_reference)")
    dt = float(getattr(controller, "dt", 0.1) if dt is None else dt)
    if not (np.isfinite(dt) and dt > 0):
        raise InputError("dt", dt, "must be a positive step in seconds")
    if int(substeps) < 1:
        raise InputError("substeps", substeps, "need at least one integration step per control step")
    duration = reference.duration if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise InputError("duration", duration, "must be positive")
    deadline = dt if deadline is None else float(deadline)
    if not (np.isfinite(deadline) and deadline > 0):
        raise InputError("deadline", deadline, "must be a positive number of seconds")
    n_steps = int(np.ceil(duration / dt - 1e-9))
    x = reference.x[0].copy() if x0 is None else as_array(x0, "x0", (nx,)).copy()
    box = InputBox.from_limits(getattr(plant, "limits", None) if limits is None else limits, nu)
    keep = keepouts if isinstance(keepouts, EllipsoidConstraints) else EllipsoidConstraints(keepouts)
    faults = faults if faults is not None else FaultPlan()
    layout = getattr(plant, "layout", None)
    wrap, align = getattr(plant, "wrap_state", None), getattr(plant, "align_state", None)
    if getattr(getattr(plant, "layout", None), "attitude_form", "euler") == "euler":
        align = None
    noise, rng = _noise(state_noise, rng, faults, plant)
    disturb = _disturbance(disturbance, nu)
    backup = fallback if fallback is not None else ReferenceFallback(reference)
    if fallback is not None:
        fallback.reset(reference, x)

    t0 = float(reference.t[0])
    ts = t0 + dt * np.arange(n_steps + 1)
    xs = np.empty((n_steps + 1, nx))
    us = np.empty((n_steps, nu))
    ucmd = np.full((n_steps, nu), np.nan)
    solve, compute, cpu, iters = np.zeros(n_steps), np.zeros(n_steps), np.zeros(n_steps), np.zeros(n_steps, dtype=int)
    status, flags, messages, cons, timings = [], [], [], {}, {}
    xs[0] = x
    controller.reset(reference, x)
    commit = getattr(controller, "commit", None)
    held = box.clip(reference.input_at(t0) if u0 is None else as_array(u0, "u0", (nu,)))   # before the first input lands
    plan = None                                       # (step, planned inputs) of the last step on time
    if delay is not None and commit is not None:
        commit(held)
    for k in range(n_steps):
        t = ts[k]
        seen = x + rng.normal(size=nx) * noise if noise is not None else x
        if align is not None:      # so3: the measured rotation vector on the reference's branch
            seen = align(seen, reference.state_at(t))
        start, cpu_start = time.perf_counter(), time.process_time()
        u, info = _safe_step(controller, t, seen)
        compute[k], cpu[k] = time.perf_counter() - start, time.process_time() - cpu_start
        ucmd[k] = u if u is not None else np.nan
        if info.status == "failed" or u is None or not np.all(np.isfinite(u)):
            if "non_finite_input" not in info.flags and u is not None and not np.all(np.isfinite(u)):
                info.flags.append("non_finite_input")
            u = _backup_input(backup, t, seen, info, nu)
            info.flags.append("simulator_fallback")
            if info.status == "ok":
                info.status = "failed"
        plant_box, degraded = faults.limits(t, box, layout)
        if degraded:
            info.flags.append("actuator_degraded")
        if noise is not None:
            info.flags.append("injected_noise")
        if compute[k] > deadline:
            info.flags.append("deadline_miss")
            if delay is not None and not delay.reproducible and "simulator_fallback" not in info.flags:
                # measured delay: the late input never lands; the executive flies the next input of
                # the last plan that was on time (an MPC's), else the fallback's
                u = _late_input(plan, k, backup, t, seen, info, nu)
        elif info.planned_inputs is not None:
            plan = (k, np.asarray(info.planned_inputs, dtype=float))
        if saturate:
            clipped = plant_box.clip(u)
            if np.any(clipped != u):
                info.flags.append("saturated")
            u = clipped
        impulse = faults.force(t, dt, nu)
        if impulse is not None:
            info.flags.append("injected_impulse")
        solve[k], iters[k] = info.solve_time, info.iterations
        status.append(info.status)
        flags.append(list(info.flags))
        messages.append(info.message)
        for name, value in info.constraints.items():
            cons.setdefault(name, np.full(n_steps, np.nan))[k] = value
        for name, value in info.timings.items():
            timings.setdefault(name, np.full(n_steps, np.nan))[k] = value
        if info.status != "ok" or "deadline_miss" in info.flags:
            log.debug("step %d (t = %.2f s): %s %s %s", k, t, info.status, info.flags, info.message)
        extra = disturb(t, x) if disturb is not None else 0.0
        if impulse is not None:
            extra = extra + impulse
        latency = 0.0 if delay is None else delay.latency_for(dt, compute[k])
        us[k] = held if latency > 0.5 * dt else u      # the input acting over most of the step
        x = _integrate(plant, x, [(latency, held), (dt - latency, u)], extra, dt / int(substeps))
        if wrap is not None:       # the so3 plant keeps its rotation vector short (RobotModel.wrap_state)
            x = wrap(x)
        held = u
        if delay is not None and commit is not None:
            commit(held)
        if not np.all(np.isfinite(x)):
            raise InputError("simulation", k, "the plant state became NaN/inf (unstable run or bad input)")
        xs[k + 1] = x
        if progress is not None:
            progress(k + 1, n_steps)

    x_ref = np.column_stack([np.interp(ts, reference.t, reference.x[:, i]) for i in range(nx)])
    margin = np.array([keep.min_value(xs[k], ts[k]) for k in range(n_steps + 1)]) if len(keep) \
        else np.full(n_steps + 1, np.inf)
    meta = {"reference_kind": reference.kind, "dt": dt, "substeps": int(substeps), "saturate": bool(saturate),
            "fallback": getattr(backup, "name", type(backup).__name__), "deadline": deadline,
            "delay": "none" if delay is None else delay.describe(dt),
            "delay_reproducible": delay is None or delay.reproducible}
    if faults.active:
        meta["faults"] = faults.describe()
    for key in ("robot", "scene", "attitude_form", "chart_centre"):
        if key in reference.meta:
            meta[key] = reference.meta[key]
    if hasattr(plant, "layout"):
        meta.update(state_names=plant.layout.state_names(), input_names=plant.layout.input_names())
    return SimulationLog(getattr(controller, "name", type(controller).__name__), ts, xs, us, ucmd, x_ref, solve,
                         iters, status, flags, messages, cons, margin, meta, timings, compute, cpu)


def _late_input(plan, k: int, backup, t: float, x: np.ndarray, info: StepInfo, nu: int) -> np.ndarray:
    """The input flown when step k missed its deadline: stage k - j of the plan of step j (the last
    on time), else the fallback's (flag "simulator_fallback")."""
    if plan is not None and 0 < k - plan[0] < len(plan[1]):
        info.flags.append("previous_plan_input")
        return plan[1][k - plan[0]].copy()
    info.flags.append("simulator_fallback")
    return _backup_input(backup, t, x, info, nu)


def _integrate(plant, x: np.ndarray, pieces, extra, h: float) -> np.ndarray:
    """RK4 over consecutive (duration, input) pieces with steps of at most ``h`` (+ ``extra``, the
    disturbance force, on every piece)."""
    for duration, u in pieces:
        if duration <= 1e-12:
            continue
        n = max(1, int(np.ceil(duration / h - 1e-9)))
        u_plant = u + extra
        for _ in range(n):
            x = rk4_step(plant.f, x, u_plant, duration / n)
    return x


def _noise(state_noise, rng, faults: FaultPlan, plant):
    """(std vector or None, generator): the caller's ``state_noise`` and the fault plan's, combined
    in quadrature; the fault plan's draws come from its own seeded stream."""
    parts = []
    if state_noise is not None:
        given = np.broadcast_to(as_array(state_noise, "state_noise"), (plant.nx,)).copy()
        if np.any(given < 0):
            raise InputError("state_noise", state_noise, "standard deviations must be >= 0")
        if rng is None:
            raise InputError("rng", rng, "state noise needs a seeded numpy Generator")
        parts.append(given)
    if faults.noise.active:
        parts.append(faults.noise.vector(plant))
        rng = rng if rng is not None else faults.rng(2)
    if not parts:
        return None, rng
    return np.sqrt(sum(p**2 for p in parts)), rng


def _safe_step(controller: Controller, t: float, x: np.ndarray) -> tuple[np.ndarray | None, StepInfo]:
    """One controller step; an exception becomes a "failed" StepInfo (never a silent stop)."""
    start = time.perf_counter()
    try:
        u, info = controller.step(t, x.copy())
        return (None if u is None else np.asarray(u, dtype=float).reshape(-1)), info
    except Exception as exc:  # the run must go on; the log says why
        log.warning("controller %s raised at t = %.2f s: %s", getattr(controller, "name", "?"), t, exc)
        return None, StepInfo(solve_time=time.perf_counter() - start, status="failed", flags=["exception"],
                              message=f"{type(exc).__name__}: {exc}")


def _backup_input(backup, t: float, x: np.ndarray, info: StepInfo, nu: int) -> np.ndarray:
    """The fallback's input; zero input if the fallback fails too (flagged)."""
    try:
        u = backup.step(t, x)[0] if isinstance(backup, Controller) else backup(t, x)
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape == (nu,) and np.all(np.isfinite(u)):
            return u
        info.message += "; fallback gave no usable input"
    except Exception as exc:
        info.message += f"; fallback raised {type(exc).__name__}: {exc}"
    info.flags.append("zero_input")
    return np.zeros(nu)


def _disturbance(disturbance, nu: int):
    if disturbance is None:
        return None
    if callable(disturbance):
        return lambda t, x: as_array(disturbance(t, x), "disturbance(t, x)", (nu,))
    d = as_array(disturbance, "disturbance", (nu,))
    return lambda t, x: d
