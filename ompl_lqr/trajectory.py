"""Time-parameterised trajectories: what planners hand to controllers and what simulators log.

File format (``.npz``, numpy's zip of arrays, written atomically):
  ``t``  (N,)       times [s], strictly increasing
  ``x``  (N, nx)    states (layout of :mod:`ompl_lqr.model.layout` for robots)
  ``u``  (N, nu)    inputs; ``u[k]`` is held over [t[k], t[k+1]) (the last row repeats or is zero)
  ``meta``          a JSON string: ``kind`` (planned | smoothed | retimed | flown), ``state_names``,
                    ``input_names`` and free-form fields (robot, scene, planner, ...)

Every file of a run has the system's full state and input columns (a robot's 16 states and 8
inputs, also when only its 12 base states were planned); ``meta["planned_states"]`` lists the planned
coordinates' indices where a planner was involved. A path without timing (a sampling planner's or the
smoother's waypoints, kind planned or smoothed) is written by :func:`untimed_path`: ``t`` = 0, 1, 2, ...
(``meta["timing"]`` = "none (waypoint index)"), the held coordinates at their fixed values, inputs
zero. LQR-RRT*'s own planned trajectory is timed: its LQR steering at ``meta["dt"]``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .validation import as_array
from .errors import InputError

UNTIMED = "none (waypoint index)"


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


def untimed_path(states, state_map, kind: str, meta: dict | None = None, layout=None) -> Trajectory:
    """Waypoints (M, d) of planned coordinates as an untimed Trajectory (module doc): full states
    through ``state_map`` (a :class:`~ompl_lqr.model.state_map.StateMap`), zero inputs, ``t`` the
    waypoint index; ``layout`` (a robot's StateLayout) adds the state and input names."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    n = len(states)
    info = {"kind": kind, "timing": UNTIMED, "planned_states": state_map.states.tolist()}
    if layout is not None:
        info.update(state_names=layout.state_names(), input_names=layout.input_names())
    info.update(meta or {})
    info["kind"] = kind
    return Trajectory(np.arange(n, dtype=float), state_map.embed(states), np.zeros((n, state_map.full_nu)), info)
