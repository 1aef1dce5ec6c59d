"""Real-time execution of a controller: computation delay, deadlines, time budgets.

On a flight computer a controller running every ``dt`` reads the state at t_k, computes, and its
input reaches the actuators only when the computation is done. The simulator
(:func:`~ompl_lqr.control.simulator.simulate`, ``delay=``) models that with a
:class:`ComputationDelay`: over [t_k, t_k + L) the actuators still hold the previous input, the new
one acts from t_k + L. L is

* ``fixed`` (the reproducible default): a fixed latency, by default one control period (the input
  computed from x(t_k) acts over [t_{k+1}, t_{k+2}): "one step late"), so the flown trajectory
  never depends on how long a solve took;
* ``measured``: the step's measured computation time (realistic, not reproducible).

The deadline is the control period: a step whose computation (measured by the simulator around
``controller.step``) takes longer is a *deadline miss*, flagged and counted (:func:`deadline_report`)
whatever the model. Under a fixed latency the flight goes on as if the input had been ready (the
trajectory must not depend on the machine's load; the count says the controller would have been
late). Under the measured delay the late input is discarded and the next input of the last plan
that was on time flies instead (an MPC reports its plan: ``StepInfo.planned_inputs``; flag
"previous_plan_input"), else the simulator's fallback input ("simulator_fallback"). Holding the
last input instead ran away on bench-mpc when PANOC missed 30 steps in a row; the reference's
feed-forward (the fallback) took PANOC into a keep-out the reference grazes. Misses are counted per run
(:func:`deadline_report`) whatever the delay model.

Time budgets (:func:`realtime_settings`): every controller gets (1) deterministic iteration caps
(:data:`ITERATION_CAPS`, sized so that a solve fits the 100 ms deadline with a wide margin on a
2-core machine under load; these decide the result) and (2) where the solver can stop itself on
the clock (:data:`GUARDED`), a wall-clock guard ``max_time`` = :data:`GUARD_FRACTION` x deadline
handed to the solver's own limit (alpaqa ALM ``max_time``, OSQP ``time_limit``, ipopt
``max_wall_time``). The guard should rarely bind; when it does the step is flagged "time_guard"
(the solver's best iterate is used if feasible, else the fallback) and the run is reported as not
bit-reproducible. sqpmethod, fatrop and RTI have no such limit: their budget is the iteration cap
(RTI: one iteration), and an overrun is what the simulator's deadline check catches.

:class:`DelayCompensated` is the matching controller-side piece: knowing its latency L, it predicts
the state at t_k + L from the measurement and the input the actuators hold until then, and solves
for that time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.discretize import rk4_step
from .base import Controller, StepInfo

MODES = ("fixed", "measured")
GUARD_FRACTION = 0.8          # the solvers' wall-clock limit: 80 % of the deadline (room for the step's overhead)
REFERENCE_PERIOD = 0.1        # the caps below are for this period [s]; they scale linearly with the deadline
# Deterministic per-step iteration caps for a 100 ms deadline (measured on bench-mpc, docs/benchmarks.md):
# PANOC ~0.2 ms per inner iteration quiet (0.6 ms at load 4.6 on the 2 cores), SQP + HPIPM ~1.5 ms per
# iteration, OSQP ~15 us per iteration. Capped, no step took more than 49 ms of CPU time (bench-mpc,
# the missions with and without faults): the guard binds only when the process waits for the CPU.
ITERATION_CAPS = {
    "nmpc": {"max_iter": 3, "solver_options": {"panoc": {"max_iter": 25}}},       # <= 75 PANOC iterations
    "nmpc-alpaqa-plugin": {"max_iter": 3},
    "nmpc-ms": {"max_iter": 8},
    "nmpc-ms-ipopt": {"max_iter": 8},
    "nmpc-ms-fatrop": {"max_iter": 8},
    "nmpc-ipopt": {"max_iter": 8},
    "ltv-mpc": {"osqp": {"max_iter": 1500}},
}
# controllers whose solver honours a wall-clock limit itself (alpaqa's ALM max_time, ipopt's
# max_wall_time, OSQP's time_limit); the others (sqpmethod, fatrop, the one-iteration RTI) have
# only their iteration cap: a guard checked after the solve could only throw a finished answer away
GUARDED = ("nmpc", "nmpc-alpaqa-plugin", "nmpc-ipopt", "nmpc-ms-ipopt", "ltv-mpc")
# cap keys that count iterations (scaled with the deadline); everything else is copied
_COUNTS = ("max_iter",)


@dataclass(frozen=True)
class ComputationDelay:
    """When a step's input reaches the plant: ``mode`` "fixed" (``latency`` seconds; None: one
    control period) or "measured" (the step's computation time, capped at the period)."""

    mode: str = "fixed"
    latency: float | None = None

    def __post_init__(self):
        if self.mode not in MODES:
            raise InputError("delay.mode", self.mode, f"must be one of {MODES}")
        if self.latency is not None:
            if self.mode == "measured":
                raise InputError("delay.latency", self.latency, "a measured delay takes no fixed latency")
            if not (np.isfinite(self.latency) and self.latency >= 0):
                raise InputError("delay.latency", self.latency, "must be a finite number of seconds >= 0")

    @classmethod
    def parse(cls, text: str | None) -> "ComputationDelay | None":
        """From a command-line word: ``none`` (instant inputs), ``step`` (one period late, the
        default), ``measured``, or a fixed latency in seconds (``0.03``)."""
        if text is None:
            return cls()
        word = str(text).strip().lower()
        if word in ("none", "off", "instant"):
            return None
        if word in ("step", "fixed"):
            return cls()
        if word == "measured":
            return cls("measured")
        try:
            return cls("fixed", float(word))
        except ValueError:
            raise InputError("--delay", text, "expected none, step, measured or a latency in seconds") from None

    @property
    def reproducible(self) -> bool:
        return self.mode == "fixed"

    def latency_for(self, dt: float, compute_time: float) -> float:
        """L for one step of period ``dt`` that computed for ``compute_time`` seconds (<= dt)."""
        if self.mode == "measured":
            return float(min(max(compute_time, 0.0), dt))
        return float(dt if self.latency is None else min(self.latency, dt))

    def describe(self, dt: float) -> str:
        if self.mode == "measured":
            return "measured computation time"
        latency = dt if self.latency is None else min(self.latency, dt)
        return f"fixed {latency * 1e3:g} ms" + (" (one step late)" if latency == dt else "")


def time_budget(deadline: float) -> float:
    """The solvers' wall-clock guard for a step deadline [s]."""
    if not (np.isfinite(deadline) and deadline > 0):
        raise InputError("deadline", deadline, "must be a positive number of seconds")
    return GUARD_FRACTION * float(deadline)


def realtime_settings(name: str, deadline: float) -> dict:
    """Controller settings for ``make_controller(name, ...)`` that make one step fit ``deadline``:
    the iteration caps of :data:`ITERATION_CAPS` scaled to the deadline, and ``max_time`` (the
    wall-clock guard). Settings the caller gives explicitly should be merged over these."""
    scale = float(deadline) / REFERENCE_PERIOD
    out = {"max_time": time_budget(deadline)} if name in GUARDED else {}
    for key, value in _scaled(ITERATION_CAPS.get(name, {}), scale).items():
        out[key] = value
    return out


def _scaled(caps: dict, scale: float) -> dict:
    out = {}
    for key, value in caps.items():
        if isinstance(value, dict):
            out[key] = _scaled(value, scale)
        elif key in _COUNTS:
            out[key] = max(1, int(round(value * scale)))
        else:
            out[key] = value
    return out


def deadline_report(compute_time: np.ndarray, deadline: float | None, flags: list, cpu_time=None) -> dict:
    """Deadline statistics of a run: misses (steps computing longer than ``deadline`` on the wall
    clock), their indices (first 50), computation time p50 / p99 / max [ms], steps where a
    solver's wall-clock guard bound ("time_guard"); with ``cpu_time`` (the process's CPU time per
    step) the same statistics of it and ``cpu_misses``: on a shared machine a wall-clock miss with
    a CPU time under the deadline is the scheduler's, not the controller's."""
    ms = np.asarray(compute_time, dtype=float) * 1e3
    misses = np.flatnonzero(ms > deadline * 1e3) if deadline is not None else np.zeros(0, int)
    guard = sum(1 for f in flags if "time_guard" in f)
    out = {"deadline_ms": None if deadline is None else deadline * 1e3, "misses": int(misses.size),
           "miss_steps": misses.tolist()[:50], "time_guard_steps": int(guard), "compute_ms": _percentiles(ms)}
    if cpu_time is not None:
        cpu = np.asarray(cpu_time, dtype=float) * 1e3
        out["cpu_ms"] = _percentiles(cpu)
        out["cpu_misses"] = int(np.count_nonzero(cpu > deadline * 1e3)) if deadline is not None else 0
    return out


def _percentiles(ms: np.ndarray) -> dict:
    finite = ms[np.isfinite(ms)]
    if not finite.size:
        return {"median": None, "p99": None, "max": None}
    return {"median": float(np.median(finite)), "p99": float(np.percentile(finite, 99)), "max": float(finite.max())}


def compensated(controller: Controller, system, delay: ComputationDelay | None, dt: float) -> Controller:
    """``controller`` made aware of a fixed computation delay (:class:`DelayCompensated`); itself
    for no delay or a measured one (not known before the step)."""
    if delay is None or not delay.reproducible:
        return controller
    return DelayCompensated(controller, system, delay.latency_for(dt, 0.0))


class DelayCompensated(Controller):
    """``inner`` made aware of its computation delay ``latency`` [s]: the state at t + latency is
    predicted from the measurement with the input the actuators hold meanwhile (RK4 on
    ``system.f``, the controller's own model, ``substeps`` steps) and ``inner`` solves for that
    time. The simulator tells it the held input through :meth:`commit`. Every other attribute is
    the inner controller's (``set_keepouts``, ``payload_is_parameter``, ...)."""

    def __init__(self, inner: Controller, system, latency: float, substeps: int = 1):
        if not (np.isfinite(latency) and latency >= 0):
            raise InputError("latency", latency, "must be a finite number of seconds >= 0")
        self.inner, self.system, self.latency, self.substeps = inner, system, float(latency), max(1, int(substeps))
        self.dt = inner.dt
        self.name = getattr(inner, "name", type(inner).__name__)
        self._held = None

    def __getattr__(self, name):
        if name == "inner":   # not yet set (copying, unpickling)
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, reference, x0) -> None:
        self.inner.reset(reference, x0)
        self._held = np.asarray(reference.input_at(float(reference.t[0])), dtype=float)

    def commit(self, u) -> None:
        """The input the actuators hold until this step's input lands."""
        self._held = np.asarray(u, dtype=float).copy()
        if hasattr(self.inner, "commit"):
            self.inner.commit(u)

    def predict(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.latency == 0 or self._held is None:
            return x.copy()
        h = self.latency / self.substeps
        for _ in range(self.substeps):
            x = rk4_step(self.system.f, x, self._held, h)
        return x

    def step(self, t: float, x) -> tuple[np.ndarray, StepInfo]:
        x_ahead = self.predict(x)
        if not np.all(np.isfinite(x_ahead)):
            x_ahead = np.asarray(x, dtype=float)
        u, info = self.inner.step(t + self.latency, x_ahead)
        return u, info
