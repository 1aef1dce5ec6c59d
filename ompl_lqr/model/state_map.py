"""Planned coordinates of a bigger state: the one map between a planner's states and the full state.

The planner works on some of a system's states (the robot's 12 base states, the arm held) and
inputs (the base's force and torque); the rest are held at ``x_fixed`` / ``u_fixed``. Every
planned <-> full conversion (the LQR space, the held-coordinate system, references handed to the
controllers) goes through :class:`StateMap`, row-wise on (..., d) arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..validation import as_array


@dataclass(frozen=True)
class StateMap:
    """``states`` / ``inputs``: indices of the planned coordinates in the full state / input;
    ``x_fixed`` / ``u_fixed``: the full state / input the other coordinates are held at."""

    states: np.ndarray
    inputs: np.ndarray
    x_fixed: np.ndarray
    u_fixed: np.ndarray

    def __post_init__(self):
        x_fixed = as_array(self.x_fixed, "x_fixed", (None,))
        u_fixed = as_array(self.u_fixed, "u_fixed", (None,))
        for name, idx, n in (("states", self.states, x_fixed.size), ("inputs", self.inputs, u_fixed.size)):
            idx = np.asarray(idx, dtype=int).ravel()
            if idx.size and (idx.min() < 0 or idx.max() >= n or np.unique(idx).size != idx.size):
                raise InputError(name, idx.tolist(), f"indices must be distinct and in [0, {n})")
            object.__setattr__(self, name, idx)
        object.__setattr__(self, "x_fixed", x_fixed.copy())
        object.__setattr__(self, "u_fixed", u_fixed.copy())

    @classmethod
    def identity(cls, nx: int, nu: int) -> "StateMap":
        return cls(np.arange(nx), np.arange(nu), np.zeros(nx), np.zeros(nu))

    @classmethod
    def robot_base(cls, layout, x_fixed=None) -> "StateMap":
        """The 12 base states and 6 base inputs of a robot ``layout``; the arm held at ``x_fixed``'s
        joints (default: zero), joint torques zero."""
        x = np.zeros(layout.nx) if x_fixed is None else as_array(x_fixed, "x_fixed", (layout.nx,))
        return cls(layout.base_states, layout.base_inputs, x, np.zeros(layout.nu))

    @property
    def full_nx(self) -> int:
        return self.x_fixed.size

    @property
    def full_nu(self) -> int:
        return self.u_fixed.size

    @property
    def is_identity(self) -> bool:
        return (self.states.size == self.full_nx and np.array_equal(self.states, np.arange(self.full_nx))
                and self.inputs.size == self.full_nu and np.array_equal(self.inputs, np.arange(self.full_nu)))

    def embed(self, xs) -> np.ndarray:
        """Planned states (..., d) -> full states (..., full_nx), the rest held at ``x_fixed``."""
        return _embed(xs, self.states, self.x_fixed)

    def embed_inputs(self, us) -> np.ndarray:
        """Planned inputs (..., m) -> full inputs (..., full_nu), the rest held at ``u_fixed``."""
        return _embed(us, self.inputs, self.u_fixed)

    def project(self, x_full) -> np.ndarray:
        """Full states (..., full_nx) -> planned coordinates (..., d)."""
        return np.asarray(x_full, float)[..., self.states]

    def project_inputs(self, u_full) -> np.ndarray:
        return np.asarray(u_full, float)[..., self.inputs]


def _embed(rows, index: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    rows = np.asarray(rows, float)
    if rows.shape[-1:] != (index.size,):
        raise InputError("planned", rows.shape, f"expected {index.size} columns")
    out = np.broadcast_to(fixed, rows.shape[:-1] + fixed.shape).copy()
    out[..., index] = rows
    return out
