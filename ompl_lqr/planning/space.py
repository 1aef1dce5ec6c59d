"""The LQR state space: bounds, the LQR cost-to-go metric and LQR steering (the design card's
"custom state space").

OMPL never calls a Python ``StateSpace``'s distance or interpolate (notes, section 1), so this is our
own object. It OWNS an ``ob.RealVectorStateSpace`` (the bounds, for OMPL's samplers and checks)
and provides what LQR-RRT* needs:

* the metric V_x(x') = 1/2 (x' - x)' S_x (x' - x) + s_x'(x' - x) + c_x, S_x the steady-state Riccati
  solution of the model linearised and discretised about the sample x ("computed about the
  time-step which x_rand occurs"); s and c are 0 for this infinite-horizon form. One (S, K) per
  sample, cached; evaluated for many tree nodes in one numpy expression (:meth:`cost_to_go`);
* LQR steering (:meth:`steer`, :meth:`steer_batch`): the closed loop u = K_to (x - x_to) (clipped
  to the input limits) on the nonlinear RK4 model, many rollouts in one vectorised loop, stopped
  when a rollout reaches its target or at the step budget. Its cost is the LQR stage cost
  sum_k 1/2 (dx_k'Q dx_k + u_k'R u_k), dx relative to the target: for a linear system reaching the
  target that is exactly V_to(x_from).

Which states are planned: for a robot, ``planned="base"`` (the paper: the base's 12 states, the
arm held at a fixed configuration, the MPC commands the arm) uses the vectorised locked-arm rigid
body of :mod:`ompl_lqr.planning.fastmodel`; ``planned="all"`` plans all 16 states on the full
model (slow: one pinocchio call per row). Any :class:`~ompl_lqr.model.system.System` works.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ..checks import as_array, check_symmetric_psd
from ..discretize import series_discretization
from ..errors import InputError
from ..lqr import dlqr
from ..trajectory import Trajectory
from .fastmodel import LockedArmBase, LoopBatch, ProjectedSystem, batched_dynamics


@dataclass(frozen=True)
class LocalLQR:
    """The LQR about one state: V(x') = 1/2 dx'S dx + s'dx + c, u = K dx (dx = x' - x)."""

    x: np.ndarray
    S: np.ndarray
    s: np.ndarray
    c: float
    K: np.ndarray


@dataclass
class SteerBatch:
    """m closed-loop rollouts: ``states`` (m, N+1, d) (rows past ``steps[i]`` repeat the end state),
    ``controls`` (m, N, nu), ``steps`` (m,) steps taken, ``cost`` (m,), ``reached`` (m,)."""

    states: np.ndarray
    controls: np.ndarray
    steps: np.ndarray
    cost: np.ndarray
    reached: np.ndarray

    def trajectory(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(states (n+1, d), controls (n, nu)) of rollout ``i``."""
        n = int(self.steps[i])
        return self.states[i, : n + 1], self.controls[i, :n]


@dataclass
class Steer:
    """One LQR steering result."""

    states: np.ndarray
    controls: np.ndarray
    cost: float
    reached: bool


class LQRSpace:
    """Planned coordinates, their bounds, the LQR metric and LQR steering.

    Parameters
    ----------
    system: a :class:`~ompl_lqr.model.robot.RobotModel` or any ``System`` (nx, nu, f, jacobians).
    planned: ``"base"`` (robots: 12 base states, arm locked), ``"all"``, or state indices.
    bounds: (low, high), each (d,), the sampling box of the planned states.
    Q, R: LQR weights on the planned states / inputs (default identity).
    dt: step of the RK4 model and of the discretised LQR [s].
    steer_steps: the step budget of one steering (extension).
    x_fixed: the full state the unplanned coordinates are held at (robot: the arm configuration).
    reach_tolerance: a rollout has reached its target when V_target(x) <= reach_tolerance *
        max(V_target(x_from), 1e-12) (then its end state is set to the target exactly).
    u_limits: (low, high) on the planned inputs (robot default: its actuator limits); None = none.
    """

    def __init__(self, system, *, planned="base", bounds, Q=None, R=None, dt: float = 0.1,
                 steer_steps: int = 30, x_fixed=None, reach_tolerance: float = 1e-2,
                 u_limits="default", cache_size: int = 50_000):
        self.system = system
        self.full_nx, self.full_nu = int(system.nx), int(system.nu)
        self.x_fixed = np.zeros(self.full_nx) if x_fixed is None else as_array(x_fixed, "x_fixed", (self.full_nx,))
        self.u_fixed = np.zeros(self.full_nu)
        self.planned, self.inputs, self.dynamics = self._choose_dynamics(system, planned)
        d, m = self.planned.size, self.inputs.size
        self.nx, self.nu = d, m
        low, high = bounds if bounds is not None else (None, None)
        self.low = as_array(low, "bounds.low", (d,))
        self.high = as_array(high, "bounds.high", (d,))
        if np.any(self.high <= self.low):
            raise InputError("bounds", (self.low.tolist(), self.high.tolist()), "every high must exceed its low")
        self.Q, self.R = np.eye(d), np.eye(m)
        self._configure(Q=Q, R=R, dt=dt, steer_steps=steer_steps, reach_tolerance=reach_tolerance)
        self.u_low, self.u_high = self._input_limits(system, u_limits)
        self._cache: dict[bytes, LocalLQR] = {}
        self._cache_size = int(cache_size)
        self._ompl_space = None
        self.linearizations = 0

    # ------------------------------------------------------------------ set-up helpers
    def _choose_dynamics(self, system, planned):
        layout = getattr(system, "layout", None)
        everything = np.arange(system.nx), np.arange(system.nu)
        if isinstance(planned, str):
            if planned == "all":
                return (*everything, batched_dynamics(system))
            if planned == "base":
                if layout is None or not hasattr(system, "pin_model"):
                    raise InputError("planned", planned, "'base' needs a robot model; use 'all' or indices")
                joints = self.x_fixed[layout.joints]
                return layout.base_states, layout.base_inputs, LockedArmBase(system, joints)
            raise InputError("planned", planned, "must be 'base', 'all' or a list of state indices")
        idx = np.asarray(planned, dtype=int).ravel()
        if idx.size == 0 or idx.min() < 0 or idx.max() >= system.nx or np.unique(idx).size != idx.size:
            raise InputError("planned", planned, f"indices must be distinct and in [0, {system.nx})")
        if idx.size == system.nx and np.all(idx == np.arange(system.nx)):
            return (*everything, batched_dynamics(system))
        inputs = layout.base_inputs if layout is not None and np.array_equal(idx, layout.base_states) \
            else np.arange(system.nu)
        return idx, inputs, ProjectedSystem(system, idx, inputs, self.x_fixed, self.u_fixed)

    def _input_limits(self, system, u_limits):
        m = self.inputs.size
        if isinstance(u_limits, str) and u_limits == "default":
            lim = getattr(system, "limits", None)
            if lim is None:
                return np.full(m, -np.inf), np.full(m, np.inf)
            return np.asarray(lim.lower, float)[self.inputs], np.asarray(lim.upper, float)[self.inputs]
        if u_limits is None:
            return np.full(m, -np.inf), np.full(m, np.inf)
        lo, hi = u_limits
        return as_array(lo, "u_limits.low", (m,)), as_array(hi, "u_limits.high", (m,))

    def _configure(self, Q=None, R=None, dt=None, steer_steps=None, reach_tolerance=None) -> None:
        """Validate and set the LQR settings that are given (None keeps the current value)."""
        if Q is not None:
            self.Q = check_symmetric_psd(_weight(Q, self.nx, "Q"), "Q")
        if R is not None:
            self.R = check_symmetric_psd(_weight(R, self.nu, "R"), "R", strict=True)
        if dt is not None:
            if not (np.isfinite(dt) and dt > 0):
                raise InputError("dt", dt, "must be a positive step in seconds")
            self.dt = float(dt)
        if steer_steps is not None:
            if int(steer_steps) < 1:
                raise InputError("steer_steps", steer_steps, "must be >= 1")
            self.steer_steps = int(steer_steps)
        if reach_tolerance is not None:
            if not (0 < reach_tolerance < 1):
                raise InputError("reach_tolerance", reach_tolerance, "must be in (0, 1)")
            self.reach_tolerance = float(reach_tolerance)

    def replace(self, **settings) -> "LQRSpace":
        """A copy with other LQR settings (dt, steer_steps, Q, R, reach_tolerance) sharing the model,
        bounds and the owned OMPL space (so it plans on the same SpaceInformation)."""
        bad = sorted(set(settings) - {"dt", "steer_steps", "Q", "R", "reach_tolerance"})
        if bad:
            raise InputError(bad[0], settings[bad[0]], "not an LQRSpace setting")
        self.ompl_space()  # built before the copy, so both share it
        other = copy.copy(self)
        other._configure(**settings)
        other._cache = {}
        other.linearizations = 0
        return other

    @property
    def is_fast(self) -> bool:
        """True when steering runs on a vectorised model (not one call per rollout)."""
        return not isinstance(self.dynamics, (LoopBatch, ProjectedSystem))

    # ------------------------------------------------------------------ OMPL side
    def ompl_space(self):
        """The owned ``ob.RealVectorStateSpace`` with the sampling bounds (built once)."""
        if self._ompl_space is None:
            from ompl import base as ob

            space = ob.RealVectorStateSpace(self.nx)
            b = ob.RealVectorBounds(self.nx)
            for i in range(self.nx):
                b.setLow(i, float(self.low[i]))
                b.setHigh(i, float(self.high[i]))
            space.setBounds(b)
            self._ompl_space = space
        return self._ompl_space

    def to_numpy(self, state) -> np.ndarray:
        """An OMPL RealVector state -> (d,) array."""
        return np.fromiter((state[i] for i in range(self.nx)), float, self.nx)

    def set_state(self, state, x) -> None:
        """Write (d,) values into an OMPL state."""
        for i in range(self.nx):
            state[i] = float(x[i])

    def new_state(self, si, x):
        """A fresh OMPL state of ``si`` holding ``x`` (owned by the caller)."""
        s = si.allocState()
        self.set_state(s, x)
        return s

    # ------------------------------------------------------------------ planned <-> full
    def embed(self, xs) -> np.ndarray:
        """Planned states (..., d) -> full states (..., full_nx), the rest held at ``x_fixed``."""
        xs = np.asarray(xs, float)
        out = np.broadcast_to(self.x_fixed, xs.shape[:-1] + (self.full_nx,)).copy()
        out[..., self.planned] = xs
        return out

    def embed_inputs(self, us) -> np.ndarray:
        us = np.asarray(us, float)
        out = np.broadcast_to(self.u_fixed, us.shape[:-1] + (self.full_nu,)).copy()
        out[..., self.inputs] = us
        return out

    def project(self, x_full) -> np.ndarray:
        """Full state(s) -> planned coordinates."""
        return np.asarray(x_full, float)[..., self.planned]

    def to_trajectory(self, states, controls, meta: dict | None = None) -> Trajectory:
        """Planned states (N+1, d) and controls (N, nu) at step ``dt`` -> a full-state Trajectory
        (kind "planned"; the last input row repeats the hold input)."""
        states = as_array(states, "states", (None, self.nx))
        controls = as_array(controls, "controls", (states.shape[0] - 1, self.nu))
        u = np.vstack([controls, np.zeros((1, self.nu))])
        info = {"kind": "planned", "dt": self.dt, "planned_states": self.planned.tolist()}
        layout = getattr(self.system, "layout", None)
        if layout is not None:
            info.update(state_names=layout.state_names(), input_names=layout.input_names())
        info.update(meta or {})
        return Trajectory(self.dt * np.arange(states.shape[0]), self.embed(states), self.embed_inputs(u), info)

    # ------------------------------------------------------------------ sampling
    def sample_uniform(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        shape = (self.nx,) if n is None else (int(n), self.nx)
        return rng.uniform(self.low, self.high, size=shape)

    def in_bounds(self, X) -> np.ndarray:
        X = np.atleast_2d(X)
        return np.all((X >= self.low) & (X <= self.high), axis=1)

    # ------------------------------------------------------------------ the LQR metric
    def local(self, x) -> LocalLQR:
        """(S, s, c, K) of the LQR about ``x`` (linearised there, u = 0), cached per state."""
        x = np.asarray(x, float)
        key = x.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        A, B = self.dynamics.jacobians(x, np.zeros(self.nu))
        Ad, Bd = series_discretization(np.asarray(A, float), np.asarray(B, float), self.dt)
        sol = dlqr(Ad, Bd, self.Q, self.R)
        loc = LocalLQR(x.copy(), sol.S, np.zeros(self.nx), 0.0, sol.K)
        if len(self._cache) >= self._cache_size:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = loc
        self.linearizations += 1
        return loc

    def cost_to_go(self, nodes, target, local: LocalLQR | None = None) -> np.ndarray:
        """(n,) V_target(node) for nodes (n, d): the LQR cost of steering each node to ``target``."""
        nodes = np.atleast_2d(np.asarray(nodes, float))
        loc = self.local(target) if local is None else local
        dx = nodes - loc.x
        return 0.5 * np.einsum("ni,ni->n", dx @ loc.S, dx) + dx @ loc.s + loc.c

    @staticmethod
    def cost_to_go_each(x, targets: np.ndarray, S: np.ndarray) -> np.ndarray:
        """(m,) V_j(x) = 1/2 (x - t_j)' S_j (x - t_j) for m targets with their own S (m, d, d)."""
        dx = np.asarray(x, float)[None] - targets
        return 0.5 * np.einsum("mi,mij,mj->m", dx, S, dx)

    def distance(self, a, b) -> float:
        """V_b(a): the metric between two states (not symmetric)."""
        return float(self.cost_to_go(np.asarray(a, float)[None], b)[0])

    # ------------------------------------------------------------------ steering
    def rk4_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        f, h = self.dynamics.f_batch, self.dt
        k1 = f(X, U)
        k2 = f(X + 0.5 * h * k1, U)
        k3 = f(X + 0.5 * h * k2, U)
        k4 = f(X + h * k3, U)
        return X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def steer_batch(self, X0, targets, K, S, max_steps: int | None = None) -> SteerBatch:
        """m closed-loop LQR rollouts at once: from X0[i] towards targets[i] under gain K[i] (nu, d),
        reach test with S[i] (d, d). Each stops when it reaches its target (end state := target)."""
        X = np.array(X0, float, ndmin=2)
        T = np.asarray(targets, float).reshape(X.shape)
        K = np.asarray(K, float).reshape(X.shape[0], self.nu, self.nx)
        S = np.asarray(S, float).reshape(X.shape[0], self.nx, self.nx)
        N = self.steer_steps if max_steps is None else int(max_steps)
        m = X.shape[0]
        states = np.empty((m, N + 1, self.nx))
        controls = np.zeros((m, N, self.nu))
        states[:, 0] = X
        steps = np.full(m, N)
        cost = np.zeros(m)
        dx = X - T
        v0 = 0.5 * np.einsum("mi,mij,mj->m", dx, S, dx)
        tol = self.reach_tolerance * np.maximum(v0, 1e-12)
        reached = v0 <= tol
        steps[reached] = 0
        active = ~reached
        with np.errstate(all="ignore"):  # a diverging closed loop is detected below, not warned about
            self._roll(X, T, K, S, N, states, controls, steps, cost, reached, active, tol)
        return SteerBatch(states, controls, steps, cost, reached)

    def _roll(self, X, T, K, S, N, states, controls, steps, cost, reached, active, tol) -> None:
        for k in range(N):
            if not active.any():
                states[:, k + 1:] = states[:, k:k + 1]
                break
            dx = X - T
            U = np.clip(np.einsum("mij,mj->mi", K, dx), self.u_low, self.u_high)
            U[~active] = 0.0
            stage = 0.5 * (np.einsum("mi,ij,mj->m", dx, self.Q, dx) + np.einsum("mi,ij,mj->m", U, self.R, U))
            cost += np.where(active, stage, 0.0)
            X_next = self.rk4_batch(X, U)
            diverged = active & ~np.isfinite(X_next).all(axis=1)
            if diverged.any():  # the closed loop blew up (e.g. near the Euler singularity): stop there
                steps[diverged] = k
                active &= ~diverged
                U[diverged] = 0.0
            X = np.where(active[:, None], X_next, X)
            controls[:, k] = U
            dx = X - T
            v = 0.5 * np.einsum("mi,mij,mj->m", dx, S, dx)
            now = active & (v <= tol)
            if now.any():
                X[now] = T[now]
                steps[now] = k + 1
                reached |= now
                active &= ~now
            states[:, k + 1] = X

    def steer(self, x_from, x_to, max_steps: int | None = None) -> Steer:
        """The LQR steering from ``x_from`` towards ``x_to``, truncated at ``max_steps`` (default
        ``steer_steps``): (states (n+1, d), controls (n, nu), cost, reached)."""
        x_from = as_array(x_from, "x_from", (self.nx,))
        x_to = as_array(x_to, "x_to", (self.nx,))
        loc = self.local(x_to)
        out = self.steer_batch(x_from[None], x_to[None], loc.K[None], loc.S[None], max_steps)
        xs, us = out.trajectory(0)
        return Steer(xs.copy(), us.copy(), float(out.cost[0]), bool(out.reached[0]))

    def edge_cost(self, states, controls, target) -> float:
        """The LQR stage cost of a trajectory measured relative to ``target`` (its end state)."""
        dx = np.asarray(states, float)[:-1] - np.asarray(target, float)
        u = np.asarray(controls, float)
        return float(0.5 * (np.einsum("ni,ij,nj->", dx, self.Q, dx) + np.einsum("ni,ij,nj->", u, self.R, u)))


def _weight(value, n: int, field: str) -> np.ndarray:
    arr = as_array(value, field)
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    if arr.shape == (n,):
        return np.diag(arr)
    return as_array(arr, field, (n, n))
