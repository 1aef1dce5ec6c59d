"""Closed-loop simulation: a controller flies a reference on the nonlinear plant.

The plant is any System (the pinocchio :class:`~ompl_lqr.model.robot.RobotModel` for the robot),
integrated with ``substeps`` RK4 steps per controller step (finer than the controller's model). Per
step the controller sees the (optionally noisy) state, returns an input, the input is saturated to
the actuator limits (optional) and a disturbance (generalised force in input coordinates, optional)
is added before it reaches the plant.

A controller that raises, returns a non-finite input or reports "failed" does not stop the run: the
step is flagged and the fallback input is used (``fallback``: a Controller, or by default the
reference input at that time, saturated). Everything lands in the :class:`SimulationLog`.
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
from .reference import check_timed

log = logging.getLogger(__name__)


@dataclass
class SimulationLog:
    """Per-step record of a closed-loop run: states x[0..K], inputs u[0..K-1] (as applied to the
    plant, before the disturbance), commanded inputs, solve times [s], iterations, statuses, flags,
    messages, named constraint margins (NaN where a step did not report one), the plant's true
    keep-out margin ``keepout_margin`` (min over obstacles of (p-c)'P(p-c) - 1 at x[k]) and the
    reference sampled at the same times."""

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
                              "p95": _stat(lambda a: np.percentile(a, 95), st), "max": _stat(np.max, st)},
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
        return out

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
                       d["messages"].tolist(), cons, d["keepout_margin"], timings=timings)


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
             progress: Callable[[int, int], None] | None = None) -> SimulationLog:
    """Fly ``reference`` with ``controller`` on ``plant``; see the module docstring.

    ``x0`` defaults to the reference's first state; ``duration`` to the reference's; ``dt`` to the
    controller's step. ``limits``: ActuatorLimits for saturation (default ``plant.limits``).
    ``disturbance``: a constant (nu,) generalised force or ``d(t, x) -> (nu,)``. ``state_noise``:
    standard deviations (scalar or (nx,)) of Gaussian noise on the state the controller sees, drawn
    from ``rng``. ``keepouts``: an EllipsoidSet (or EllipsoidConstraints) to log the true margins
    against.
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
    n_steps = int(np.ceil(duration / dt - 1e-9))
    x = reference.x[0].copy() if x0 is None else as_array(x0, "x0", (nx,)).copy()
    box = InputBox.from_limits(getattr(plant, "limits", None) if limits is None else limits, nu)
    keep = keepouts if isinstance(keepouts, EllipsoidConstraints) else EllipsoidConstraints(keepouts)
    noise = None
    if state_noise is not None:
        noise = np.broadcast_to(as_array(state_noise, "state_noise"), (nx,)).copy()
        if np.any(noise < 0):
            raise InputError("state_noise", state_noise, "standard deviations must be >= 0")
        if rng is None:
            raise InputError("rng", rng, "state noise needs a seeded numpy Generator")
    disturb = _disturbance(disturbance, nu)
    backup = fallback if fallback is not None else ReferenceFallback(reference)
    if fallback is not None:
        fallback.reset(reference, x)

    t0 = float(reference.t[0])
    ts = t0 + dt * np.arange(n_steps + 1)
    xs = np.empty((n_steps + 1, nx))
    us = np.empty((n_steps, nu))
    ucmd = np.full((n_steps, nu), np.nan)
    solve, iters = np.zeros(n_steps), np.zeros(n_steps, dtype=int)
    status, flags, messages, cons, timings = [], [], [], {}, {}
    xs[0] = x
    controller.reset(reference, x)
    h = dt / int(substeps)
    for k in range(n_steps):
        t = ts[k]
        seen = x + rng.normal(size=nx) * noise if noise is not None else x
        u, info = _safe_step(controller, t, seen)
        ucmd[k] = u if u is not None else np.nan
        if info.status == "failed" or u is None or not np.all(np.isfinite(u)):
            if "non_finite_input" not in info.flags and u is not None and not np.all(np.isfinite(u)):
                info.flags.append("non_finite_input")
            u = _backup_input(backup, t, seen, info, nu)
            info.flags.append("simulator_fallback")
            if info.status == "ok":
                info.status = "failed"
        if saturate:
            clipped = box.clip(u)
            if np.any(clipped != u):
                info.flags.append("saturated")
            u = clipped
        us[k] = u
        solve[k], iters[k] = info.solve_time, info.iterations
        status.append(info.status)
        flags.append(list(info.flags))
        messages.append(info.message)
        for name, value in info.constraints.items():
            cons.setdefault(name, np.full(n_steps, np.nan))[k] = value
        for name, value in info.timings.items():
            timings.setdefault(name, np.full(n_steps, np.nan))[k] = value
        if info.status != "ok":
            log.info("step %d (t = %.2f s): %s %s %s", k, t, info.status, info.flags, info.message)
        u_plant = u + disturb(t, x) if disturb is not None else u
        for _ in range(int(substeps)):
            x = rk4_step(plant.f, x, u_plant, h)
        if not np.all(np.isfinite(x)):
            raise InputError("simulation", k, "the plant state became NaN/inf (unstable run or bad input)")
        xs[k + 1] = x
        if progress is not None:
            progress(k + 1, n_steps)

    x_ref = np.column_stack([np.interp(ts, reference.t, reference.x[:, i]) for i in range(nx)])
    margin = np.array([keep.min_value(xs[k], ts[k]) for k in range(n_steps + 1)]) if len(keep) \
        else np.full(n_steps + 1, np.inf)
    meta = {"reference_kind": reference.kind, "dt": dt, "substeps": int(substeps), "saturate": bool(saturate),
            "fallback": getattr(backup, "name", type(backup).__name__)}
    for key in ("robot", "scene"):
        if key in reference.meta:
            meta[key] = reference.meta[key]
    if hasattr(plant, "layout"):
        meta.update(state_names=plant.layout.state_names(), input_names=plant.layout.input_names())
    return SimulationLog(getattr(controller, "name", type(controller).__name__), ts, xs, us, ucmd, x_ref, solve,
                         iters, status, flags, messages, cons, margin, meta, timings)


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
