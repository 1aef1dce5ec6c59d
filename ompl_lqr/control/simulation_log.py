"""The record of one closed-loop flight (:func:`~.simulator.simulate` returns it): states, applied
and commanded inputs, the reference, per-step solver status, flags, timings and constraint values;
its summary (solve times, deadline misses, tracking error, keep-out margins), the flown trajectory,
and saving / loading as ``<stem>.npz`` + ``<stem>_log.npz`` (atomic writes)."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_json
from ..trajectory import Trajectory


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
