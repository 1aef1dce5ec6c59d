"""The LQR set-point tracker: infinite-horizon LQR regulation of a nonlinear model to set-points.

    u_k = clip(ubar(r) + K(r) (x_k - r)),   x_{k+1} = RK4(x_k, u_k, h),

with ``K(r) = dlqr`` of the model linearised at the set-point ``(r, ubar(r))`` (cached per
set-point) and the inputs clipped to the actuator limits. It is the closed loop behind the
planning layer's LQR re-timing (``planning/retiming.py``) and its LQR-steer shortcuts
(``planning/smoothing.py``); a waypoint becomes a set-point with :func:`hover_setpoint`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..lqr import dlqr
from ..model.discretize import DiscreteModel
from ..validation import as_array

Array = np.ndarray


@dataclass
class SetpointTracker:
    """Infinite-horizon LQR regulation of the nonlinear ``system`` to set-points.

    ``Q``, ``R`` default to identity; ``limits`` (an ActuatorLimits or None) clips the input;
    ``ubar(x_ref)`` is the equilibrium input at a set-point (zero by default: free flyers and double
    integrators hover with u = 0). Gains are cached per set-point; with ``gain_channels`` and
    ``gain_resolution`` the cache key is only those channels rounded to the resolution (e.g. the
    robot's attitude and joints: a free flyer's linearisation at hover does not depend on its
    position), so a densely sampled path costs a bounded number of linearisations.
    """

    system: object
    h: float = 0.05
    Q: Array | None = None
    R: Array | None = None
    limits: object | None = None
    ubar: Callable[[Array], Array] | None = None
    method: str = "series"
    gain_channels: Sequence[int] | None = None
    gain_resolution: float | None = None
    nx: int = field(init=False)
    nu: int = field(init=False)
    _gains: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self.model = DiscreteModel(self.system, self.h, method=self.method)
        nx, nu = self.nx, self.nu = self.system.nx, self.system.nu
        self.Q = np.eye(nx) if self.Q is None else as_array(self.Q, "Q", (nx, nx))
        self.R = np.eye(nu) if self.R is None else as_array(self.R, "R", (nu, nu))

    def equilibrium_input(self, x_ref: Array) -> Array:
        return np.zeros(self.nu) if self.ubar is None else np.asarray(self.ubar(x_ref), float)

    def gain_key(self, x_ref: Array) -> bytes:
        x = np.asarray(x_ref, float)
        if self.gain_channels is None or self.gain_resolution is None:
            return np.round(x, 9).tobytes()
        return np.round(x[list(self.gain_channels)] / self.gain_resolution).astype(np.int64).tobytes()

    def gain(self, x_ref: Array) -> Array:
        key = self.gain_key(x_ref)
        K = self._gains.get(key)
        if K is None:
            A, B = self.model.jacobians(x_ref, self.equilibrium_input(x_ref))
            K = dlqr(A, B, self.Q, self.R).K
            self._gains[key] = K
        return K

    def control(self, x: Array, x_ref: Array, K: Array | None = None, u_ff: Array | None = None) -> Array:
        """clip(u_ff + K (x - x_ref)); ``u_ff`` defaults to the equilibrium input at ``x_ref`` and ``K``
        to its cached gain."""
        K = self.gain(x_ref) if K is None else K
        u = (self.equilibrium_input(x_ref) if u_ff is None else u_ff) + K @ (x - x_ref)
        return self.limits.clip(u) if self.limits is not None else u

    def steer(self, x0: Array, x_target: Array, *, tol: float, max_steps: int,
              channels: Sequence[int] | None = None) -> tuple[Array, Array, bool]:
        """Closed loop from ``x0`` toward ``x_target`` until ``max |x - x_target|`` over ``channels``
        is <= ``tol``: (states (k+1, nx), inputs (k, nu), reached)."""
        idx = slice(None) if channels is None else np.asarray(channels, int)
        K = self.gain(x_target)
        xs, us = [np.asarray(x0, float)], []
        for _ in range(int(max_steps)):
            if np.max(np.abs(xs[-1][idx] - x_target[idx])) <= tol:
                return np.array(xs), np.array(us).reshape(-1, self.nu), True
            u = self.control(xs[-1], x_target, K)
            us.append(u)
            xs.append(self.model.step(xs[-1], u))
        reached = bool(np.max(np.abs(xs[-1][idx] - x_target[idx])) <= tol)
        return np.array(xs), np.array(us).reshape(-1, self.nu), reached


def hover_setpoint(x: Array, channels: Sequence[int] | None, hold: Array | None = None) -> Array:
    """The waypoint ``x`` as a hover set-point over the listed ``channels`` (None: ``x`` as is).

    The velocity half of the state (indices >= nx // 2: rates of the mechanical layout
    [coordinates, rates]) is zeroed unless listed; unlisted *coordinates* keep their value: ``hold``'s
    (the current / start state) when given, else ``x``'s own. (Earlier every unlisted channel was
    zeroed, which silently sent e.g. the arm joints to 0 when only the base channels were listed.)"""
    r = np.array(x, dtype=float)
    if channels is None:
        return r
    listed = np.zeros(r.size, bool)
    listed[list(channels)] = True
    rates = np.arange(r.size) >= r.size // 2
    r[rates & ~listed] = 0.0
    if hold is not None:
        held = ~rates & ~listed
        r[held] = np.asarray(hold, float)[held]
    return r
