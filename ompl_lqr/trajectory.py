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
import zipfile
import zlib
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
        """A trajectory file (module doc); anything else (empty, truncated, text, a pickle, arrays of
        the wrong type or shape, more than MAX_SAMPLES samples) is an InputError naming the file."""
        path = Path(path)

        def fail(reason: str) -> InputError:
            return InputError("trajectory file", str(path), f"cannot read a trajectory: {reason}")

        try:
            with open(path, "rb") as fh:
                head = fh.read(8)
        except OSError as exc:
            raise fail(f"{exc.strerror or exc}") from None
        if not head.startswith(b"PK"):
            raise fail(f"{_looks_like(head)}, not an .npz (a zip of numpy arrays)")
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [k for k in ARRAYS if k not in data.files]
                if missing:
                    raise fail(f"no array {missing[0]!r} (has {sorted(data.files)})")
                _check_sizes(data, fail)
                arrays = {k: data[k] for k in ARRAYS}
        except InputError:
            raise
        except ValueError as exc:
            if "allow_pickle" in str(exc):
                raise fail("an array holds Python objects (pickled data, never loaded: unsafe)") from None
            raise fail(f"a damaged .npz? (ValueError: {' '.join(str(exc).split())[:120]})") from None
        except (OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            raise fail(f"a damaged or truncated .npz? ({type(exc).__name__}: "
                       f"{' '.join(str(exc).split())[:120]})") from None
        for key in ("t", "x", "u"):
            if arrays[key].dtype.kind not in "fiu":
                raise fail(f"array {key!r} holds {arrays[key].dtype} values, not numbers")
        try:
            meta = json.loads(str(arrays["meta"]))
        except ValueError:
            raise fail("array 'meta' is not a JSON text") from None
        if not isinstance(meta, dict):
            raise fail(f"'meta' must be a JSON object, got {type(meta).__name__}")
        try:
            traj = cls(arrays["t"], arrays["x"], arrays["u"], meta)
        except InputError as exc:
            raise fail(f"{exc.field}: {exc.reason}") from None
        if len(traj) == 0:
            raise fail("has no samples")
        return traj


ARRAYS = ("t", "x", "u", "meta")
MAX_SAMPLES = 10_000_000   # rows of one file (~1.3 GB of states for a 16-state robot): refuse, do not allocate


def _check_sizes(data, fail) -> None:
    """Refuse arrays longer than MAX_SAMPLES rows from their headers, before reading them."""
    for key in ("t", "x", "u"):
        with data.zip.open(f"{key}.npy") as fh:
            version = np.lib.format.read_magic(fh)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape = read(fh)[0]
        if len(shape) and shape[0] > MAX_SAMPLES:
            raise fail(f"array {key!r} has {shape[0]} samples, more than the {MAX_SAMPLES} allowed")


def _looks_like(head: bytes) -> str:
    if not head:
        return "the file is empty"
    if head.startswith(b"\x93NUMPY"):
        return "it is a single numpy array (.npy)"
    if head[:1] == b"\x80":
        return "it is a Python pickle (never loaded: unsafe)"
    if all(32 <= b < 127 or b in (9, 10, 13) for b in head):
        return "it is a text file"
    return "unknown binary content"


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
