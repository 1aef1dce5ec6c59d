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
body of :mod:`ompl_lqr.model.batched`; ``planned="all"`` plans all 16 states on the full
model (slow: one pinocchio call per row). Any :class:`~ompl_lqr.model.system.System` works.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ..validation import as_array, check_symmetric_psd
from ..model.discretize import series_discretization
from ..errors import InputError
from ..lqr import dlqr
from ..trajectory import Trajectory
from ..model.batched import AffineBatch, LockedArmBase, LoopBatch, ProjectedSystem, batched_dynamics

SETTINGS = ("dt", "steer_steps", "Q", "R", "reach_tolerance", "metric", "attitude_bin", "steer_model",
            "connect_steps")


@dataclass(frozen=True)
class LocalLQR:
    """The LQR about one state: V(x') = 1/2 dx'S dx + s'dx + c, u = K dx (dx = x' - x)."""

    x: np.ndarray
    S: np.ndarray
    s: np.ndarray
    c: float
    K: np.ndarray
    entry: int = -1     # index of the cached linear model (:class:`LinearEntry`) this LQR uses


@dataclass(frozen=True)
class LinearEntry:
    """The discrete LQR about one operating point and its closed loop, precomputed for steering.

    ``Phi[k] = A_cl^k`` (k = 0..horizon), ``KPhi[k] = K A_cl^k`` (the input after k steps per unit
    initial offset), ``M[k] = Phi[k]' S Phi[k]`` (V after k steps = 1/2 dx0' M[k] dx0)."""

    x_op: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    S: np.ndarray
    Phi: np.ndarray
    KPhi: np.ndarray
    M: np.ndarray
    G: np.ndarray      # G[k] = sum_{j<k} A_cl^j: response to a constant drift per step


METRICS = ("sample", "attitude_grid", "goal")
STEER_MODELS = ("linear", "nonlinear")


@dataclass
class SteerBatch:
    """m closed-loop rollouts: ``states`` (m, N+1, d) (rows past ``steps[i]`` repeat the end state),
    ``controls`` (m, N, nu), ``steps`` (m,) steps taken, ``cost`` (m,), ``reached`` (m,)."""

    states: np.ndarray
    controls: np.ndarray
    steps: np.ndarray
    cost: np.ndarray
    reached: np.ndarray
    within_limits: np.ndarray | None = None   # (m,) controls inside the input limits (None: clipped)

    def feasible(self) -> np.ndarray:
        """(m,) reached and inside the input limits."""
        return self.reached if self.within_limits is None else self.reached & self.within_limits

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
                 u_limits="default", cache_size: int = 50_000, metric: str = "attitude_grid",
                 attitude_bin: float = 0.25, steer_model: str = "linear", connect_steps: int | None = None):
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
        self.attitude_indices, self.rate_indices = self._attitude_and_rates(system)
        self.connect_steps = None
        self.goal_point = None
        self._configure(Q=Q, R=R, dt=dt, steer_steps=steer_steps, reach_tolerance=reach_tolerance,
                        metric=metric, attitude_bin=attitude_bin, steer_model=steer_model,
                        connect_steps=connect_steps)
        self.u_low, self.u_high = self._input_limits(system, u_limits)
        self._cache: dict[bytes, LocalLQR] = {}
        self._cache_size = int(cache_size)
        self._entries: list[LinearEntry] = []
        self._entry_index: dict[bytes, int] = {}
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

    def _attitude_and_rates(self, system):
        """Planned-coordinate indices of the base attitude and of all velocities (robots), else
        (empty, empty): the attitude grid then quantises every coordinate."""
        layout = getattr(system, "layout", None)
        if layout is None:
            return np.zeros(0, int), np.zeros(0, int)
        where = {int(j): i for i, j in enumerate(self.planned)}
        def pick(sl):
            return np.array([where[j] for j in np.arange(layout.nx)[sl] if j in where], int)
        rates = np.concatenate([pick(layout.linear_velocity), pick(layout.attitude_rate), pick(layout.joint_rates)])
        return pick(layout.attitude), rates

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

    def _configure(self, Q=None, R=None, dt=None, steer_steps=None, reach_tolerance=None, metric=None,
                   attitude_bin=None, steer_model=None, connect_steps=None) -> None:
        """Validate and set the LQR settings that are given (None keeps the current value)."""
        if metric is not None:
            if metric not in METRICS:
                raise InputError("metric", metric, f"must be one of {METRICS}")
            self.metric = metric
        if attitude_bin is not None:
            if not (np.isfinite(attitude_bin) and attitude_bin > 0):
                raise InputError("attitude_bin", attitude_bin, "must be a positive angle in rad")
            self.attitude_bin = float(attitude_bin)
        if steer_model is not None:
            if steer_model not in STEER_MODELS:
                raise InputError("steer_model", steer_model, f"must be one of {STEER_MODELS}")
            self.steer_model = steer_model
        if connect_steps is not None:
            if int(connect_steps) < 1:
                raise InputError("connect_steps", connect_steps, "must be >= 1")
            self.connect_steps = int(connect_steps)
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
        bad = sorted(set(settings) - set(SETTINGS))
        if bad:
            raise InputError(bad[0], settings[bad[0]], "not an LQRSpace setting")
        self.ompl_space()  # built before the copy, so both share it
        other = copy.copy(self)
        other._configure(**settings)
        other._cache = {}
        other._entries, other._entry_index = [], {}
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

    @property
    def state_map(self):
        """The planned <-> full map as a :class:`~ompl_lqr.model.state_map.StateMap`."""
        from ..model.state_map import StateMap

        return StateMap(self.planned, self.inputs, self.x_fixed, self.u_fixed)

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

    def sampling_box(self, anchors, attitude_band: float | None = 0.3) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the default sampling: the bounds, with the attitude narrowed to within
        ``attitude_band`` rad of the ``anchors`` (start/goal attitudes; None = full bounds)."""
        low, high = self.low.copy(), self.high.copy()
        idx = self.attitude_indices
        if attitude_band is None or idx.size == 0:
            return low, high
        A = np.atleast_2d(np.asarray(anchors, float))[:, idx]
        low[idx] = np.maximum(low[idx], A.min(axis=0) - attitude_band)
        high[idx] = np.minimum(high[idx], A.max(axis=0) + attitude_band)
        return low, high

    def in_bounds(self, X) -> np.ndarray:
        X = np.atleast_2d(X)
        return np.all((X >= self.low) & (X <= self.high), axis=1)

    # ------------------------------------------------------------------ the LQR metric
    @property
    def connect_budget(self) -> int:
        """Step budget of connections (choose-parent, rewire, goal): ``connect_steps`` or 4 x
        ``steer_steps`` (the slowest closed-loop mode needs that long to reach a target)."""
        return self.connect_steps if self.connect_steps is not None else 4 * self.steer_steps

    def operating_point(self, x) -> tuple[bytes, np.ndarray]:
        """(cache key, linearisation point) of the LQR used for target ``x`` (see ``metric``):
        ``sample``: x itself; ``goal``: the goal (``goal_point``, else the held state);
        ``attitude_grid``: at rest (velocities 0) at the attitude rounded to ``attitude_bin``
        (systems without an attitude: every coordinate rounded)."""
        x = np.asarray(x, float)
        if self.metric == "sample":
            return x.tobytes(), x
        rest = self.project(self.x_fixed).copy()
        rest[self.rate_indices] = 0.0
        if self.metric == "goal":
            return b"goal", (self.goal_point if self.goal_point is not None else rest)
        if isinstance(self.dynamics, AffineBatch):  # one linear model everywhere
            return b"affine", rest
        idx = self.attitude_indices if self.attitude_indices.size else np.arange(self.nx)
        q = np.round(x[idx] / self.attitude_bin)
        rest[idx] = q * self.attitude_bin
        return q.astype(np.int64).tobytes(), rest

    def entry(self, i: int) -> LinearEntry:
        return self._entries[i]

    def _linear_entry(self, key: bytes, x_op: np.ndarray) -> int:
        hit = self._entry_index.get(key)
        if hit is not None:
            return hit
        A, B = self.dynamics.jacobians(x_op, np.zeros(self.nu))
        Ad, Bd = series_discretization(np.asarray(A, float), np.asarray(B, float), self.dt)
        sol = dlqr(Ad, Bd, self.Q, self.R)
        N = max(self.connect_budget, self.steer_steps)
        Acl = Ad + Bd @ sol.K
        Phi = np.empty((N + 1, self.nx, self.nx))
        Phi[0] = np.eye(self.nx)
        for k in range(N):
            Phi[k + 1] = Acl @ Phi[k]
        KPhi = np.einsum("ij,kjl->kil", sol.K, Phi[:N])
        M = np.einsum("kji,jl,klm->kim", Phi, sol.S, Phi)
        G = np.concatenate([np.zeros((1, self.nx, self.nx)), np.cumsum(Phi[:N], axis=0)])
        self._entries.append(LinearEntry(x_op.copy(), Ad, Bd, sol.K, sol.S, Phi, KPhi, M, G))
        self._entry_index[key] = len(self._entries) - 1
        self.linearizations += 1
        return len(self._entries) - 1

    def local(self, x) -> LocalLQR:
        """(S, s, c, K) of the LQR for target ``x`` (about its operating point, u = 0), cached per
        state and per operating point (:meth:`operating_point`)."""
        x = np.asarray(x, float)
        key = x.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        e = self._linear_entry(*self.operating_point(x))
        ent = self._entries[e]
        loc = LocalLQR(x.copy(), ent.S, np.zeros(self.nx), 0.0, ent.K, e)
        if len(self._cache) >= self._cache_size:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = loc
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
        self._roll(X, T, K, S, N, states, controls, steps, cost, reached, active, tol)
        return SteerBatch(states, controls, steps, cost, reached)

    @property
    def divergence_limit(self) -> float:
        """A rollout whose state leaves |x_i| <= this (or whose pitch nears the Euler singularity)
        has diverged: it is stopped *before* the next step, so no step overflows."""
        return 1e3 * max(1.0, float(np.max(np.abs(np.r_[self.low, self.high]))))

    def diverging(self, X: np.ndarray) -> np.ndarray:
        """(m,) rows of X that are non-finite, beyond :attr:`divergence_limit`, or (robots) within
        0.1 rad of pitch = +-pi/2 where the ZYX Euler rates blow up."""
        X = np.atleast_2d(X)
        bad = ~(np.abs(X).max(axis=1) <= self.divergence_limit)    # NaN-safe
        if self.attitude_indices.size == 3:
            bad |= ~(np.abs(X[:, self.attitude_indices[1]]) <= 0.5 * np.pi - 0.1)
        return bad

    def _roll(self, X, T, K, S, N, states, controls, steps, cost, reached, active, tol) -> None:
        for k in range(N):
            if not active.any():
                states[:, k + 1:] = states[:, k:k + 1]
                break
            dx = X - T
            U = np.clip(np.einsum("mij,mj->mi", K, dx), self.u_low, self.u_high)
            U[~active] = 0.0
            stage = 0.5 * (np.einsum("mi,ij,mj->m", dx, self.Q, dx) + np.einsum("mi,ij,mj->m", U, self.R, U))
            diverged = active & self.diverging(X)
            if diverged.any():  # the closed loop is blowing up (e.g. near the Euler singularity): stop there
                steps[diverged] = k
                active &= ~diverged
                U[diverged] = 0.0
            cost += np.where(active, stage, 0.0)
            # only live rows are stepped (stopped ones from their target, a harmless point)
            X_next = self.rk4_batch(np.where(active[:, None], X, T), U)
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

    def steer_linear(self, X0, targets, entries, max_steps: int | None = None) -> SteerBatch:
        """m steers on the LINEAR closed loop about each target in one einsum: with dx = x - target,
        u = K dx and the model linearised at the operating point x_op (at rest),
        dx_{k+1} = A_cl dx_k + g, g = (A - I)(target - x_op) (nonzero when the target moves), so
        dx_k = A_cl^k dx_0 + G_k g. entries[i] is the :class:`LinearEntry` id of target i (one id
        for all). A steer reaches its target at the first k with V_k <= reach_tolerance V_0 (end
        state := target; only rest targets can be reached); cost = the stage-cost sum over the
        taken steps (= V_0 - V_k for a rest target); ``within_limits``: every input inside limits."""
        X = np.array(X0, float, ndmin=2)
        T = np.asarray(targets, float).reshape(X.shape)
        m = X.shape[0]
        N = self.steer_steps if max_steps is None else int(max_steps)
        ids = np.broadcast_to(np.asarray(entries, int), (m,))
        dx0 = X - T
        if np.all(ids == ids[0]):
            ent = self._entries[int(ids[0])]
            if ent.Phi.shape[0] <= N:
                raise InputError("max_steps", N, f"exceeds the precomputed horizon {ent.Phi.shape[0] - 1}")
            g = (T - ent.x_op) @ (ent.A - np.eye(self.nx)).T       # drift of a target that moves
            # (k, d, d) @ (d, m) -> (k, d, m): plain matmuls (BLAS), not multi-operand einsum
            dX = (np.matmul(ent.Phi[: N + 1], dx0.T) + np.matmul(ent.G[: N + 1], g.T)).transpose(2, 0, 1)
            K = np.broadcast_to(ent.K, (m,) + ent.K.shape)
            S = np.broadcast_to(ent.S, (m,) + ent.S.shape)
        else:
            ents = [self._entries[i] for i in ids]
            g = np.stack([(T[j] - e.x_op) @ (e.A - np.eye(self.nx)).T for j, e in enumerate(ents)])
            dX = (np.matmul(np.stack([e.Phi[: N + 1] for e in ents]), dx0[:, None, :, None])
                  + np.matmul(np.stack([e.G[: N + 1] for e in ents]), g[:, None, :, None]))[..., 0]
            K = np.stack([e.K for e in ents])
            S = np.stack([e.S for e in ents])
        U = np.matmul(dX[:, :N], np.swapaxes(K, 1, 2))
        V = 0.5 * (np.matmul(dX, S) * dX).sum(axis=2)
        tol = self.reach_tolerance * np.maximum(V[:, 0], 1e-12)
        hit = V <= tol[:, None]
        reached = hit.any(axis=1)
        steps = np.where(reached, np.argmax(hit, axis=1), N)
        k = np.arange(N + 1)
        after = k[None, :] >= steps[:, None]                      # (m, N+1): at/after the end
        end = np.where(reached[:, None], 0.0, dX[np.arange(m), steps])
        dX = np.where(after[:, :, None], end[:, None, :], dX)
        U = np.where(after[:, :N, None], 0.0, U)
        within = np.all((U >= self.u_low) & (U <= self.u_high), axis=(1, 2))
        live = ~after[:, :N]
        cost = 0.5 * (((dX[:, :N] @ self.Q) * dX[:, :N]).sum(axis=2) + ((U @ self.R) * U).sum(axis=2))
        cost = np.where(live, cost, 0.0).sum(axis=1)
        return SteerBatch(T[:, None, :] + dX, U, steps, cost, reached, within)

    def steer_many(self, X0, targets, locals_, max_steps: int | None = None) -> SteerBatch:
        """Steer X0[i] -> targets[i] with the LQR ``locals_[i]`` (a LocalLQR or a list of them) on
        the model ``steer_model`` says (linear closed loop, or clipped nonlinear RK4 rollout)."""
        X = np.array(X0, float, ndmin=2)
        locs = [locals_] * X.shape[0] if isinstance(locals_, LocalLQR) else list(locals_)
        if self.steer_model == "linear":
            return self.steer_linear(X, targets, np.array([l.entry for l in locs]), max_steps)
        return self.steer_batch(X, targets, np.array([l.K for l in locs]), np.array([l.S for l in locs]), max_steps)

    def track_nonlinear(self, x0, targets, steps) -> tuple[np.ndarray, np.ndarray]:
        """Fly a chain of edges on the nonlinear RK4 model: edge j runs u = clip(K_j (x - t_j)) for
        steps[j] steps (K_j of target t_j). Returns (states (sum+1, d), controls (sum, nu)); a flight
        that diverges (:meth:`diverging`) stops there, so it returns fewer states than sum + 1."""
        x = np.asarray(x0, float)[None].copy()
        xs, us = [x[0].copy()], []
        for t, n in zip(np.asarray(targets, float), steps):
            K = self.local(t).K
            for _ in range(int(n)):
                if self.diverging(x)[0]:
                    return np.array(xs), np.array(us).reshape(-1, self.nu)
                u = np.clip((x - t) @ K.T, self.u_low, self.u_high)
                x = self.rk4_batch(x, u)
                xs.append(x[0].copy())
                us.append(u[0])
        return np.array(xs), np.array(us).reshape(-1, self.nu)

    def steer(self, x_from, x_to, max_steps: int | None = None) -> Steer:
        """The LQR steering from ``x_from`` towards ``x_to``, truncated at ``max_steps`` (default
        ``steer_steps``): (states (n+1, d), controls (n, nu), cost, reached)."""
        x_from = as_array(x_from, "x_from", (self.nx,))
        x_to = as_array(x_to, "x_to", (self.nx,))
        out = self.steer_many(x_from[None], x_to[None], self.local(x_to), max_steps)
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
