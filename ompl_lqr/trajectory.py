"""Time-parameterised trajectories: what planners hand to controllers and what simulators log.

File format (``.npz``, numpy's zip of arrays, written atomically):
  ``t``  (N,)       times [s], strictly increasing
  ``x``  (N, nx)    states (layout of :mod:`ompl_lqr.model.layout` for robots)
  ``u``  (N, nu)    inputs; ``u[k]`` is held over [t[k], t[k+1]) (the last row repeats or is zero)
  ``meta``          a JSON string: ``kind`` (planned | smoothed | retimed | flown), ``state_names``,
                    ``input_names`` and free-form fields (robot, scene, planner, ...)
A path without timing (a planner's or smoother's output) uses ``t`` = 0, 1, 2, ... and ``kind`` says so.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .validation import as_array
from .errors import InputError


@dataclass
class Trajectory:
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = as_array(self.t, "trajectory.t", (None,))
        n = self.t.size
        self.x = as_array(self.x, "trajectory.x", (n, None))
        self.u = as_array(self.u, "trajectory.u", (n, None))
        if n and np.any(np.diff(self.t) <= 0):
            raise InputError("trajectory.t", self.t, "times must be strictly increasing")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def kind(self) -> str:
        return str(self.meta.get("kind", "unknown"))

    def __len__(self) -> int:
        return self.t.size

    def state_at(self, t: float) -> np.ndarray:
        """Linear interpolation of the state, clamped to the ends."""
        return np.array([np.interp(t, self.t, self.x[:, i]) for i in range(self.x.shape[1])])

    def input_at(self, t: float) -> np.ndarray:
        """Zero-order hold of the input, clamped to the ends."""
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 1))
        return self.u[k].copy()

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, t=self.t, x=self.x, u=self.u,
                                    meta=np.array(json.dumps(self.meta, default=str)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(data["t"], data["x"], data["u"], json.loads(str(data["meta"])))
        except (OSError, KeyError, ValueError) as exc:
            raise InputError("trajectory file", str(path), f"cannot read a trajectory ({exc})") from None
