"""The LQR state space: the planned coordinates, their bounds and the OMPL side (the design card's
"custom state space"), with the LQR metric and the LQR steering composed in.

OMPL never calls a Python ``StateSpace``'s distance or interpolate (the binding limits:
docs/planning.md), so this is our own object. It OWNS an ``ob.RealVectorStateSpace`` (the
bounds, for OMPL's samplers and checks) and provides what LQR-RRT* needs:

* the metric V_x(x') = 1/2 (x' - x)' S_x (x' - x) + s_x'(x' - x) + c_x (:meth:`cost_to_go`, for many
  nodes in one numpy expression); S_x and the gain K_x come from :mod:`.local_lqr`'s cache (one
  discrete LQR per operating point; s and c are 0 for this infinite-horizon form);
* LQR steering (:meth:`steer`, :meth:`steer_many`, ...): the engines of :mod:`.steering`;
* planned <-> full states (:meth:`embed`, :meth:`project`): the space's
  :class:`~ompl_lqr.model.state_map.StateMap`.

Which states are planned: for a robot, ``planned="base"`` (the paper: the base's 12 states, the
arm held at a fixed configuration, the MPC commands the arm) uses the vectorised locked-arm rigid
body of :mod:`ompl_lqr.model.batched`; ``planned="all"`` plans all 16 states on the full
model (slow: one pinocchio call per row). Any :class:`~ompl_lqr.model.system.System` works.
The LQR settings (dt, steer_steps, Q, R, reach_tolerance, metric, ...) are the ``space`` rows of
:data:`~.parameters.PARAMETERS`.
"""
from __future__ import annotations

import copy

import numpy as np

from ..errors import InputError
from ..model.batched import LockedArmBase, LoopBatch, ProjectedSystem, batched_dynamics
from ..model.state_map import StateMap
from ..trajectory import Trajectory
from ..validation import as_array, check_symmetric_psd
from . import fixed_time_steer, kernels, parameters, steering
from .local_lqr import LinearEntry, LocalLQR, LQRCache
from .steering import Steer, SteerBatch

SETTINGS = parameters.names("space")
__all__ = ["LQRSpace", "LinearEntry", "LocalLQR", "Steer", "SteerBatch", "SETTINGS"]


class LQRSpace:
    """Planned coordinates, their bounds, the LQR metric and LQR steering.

    Parameters
    ----------
    system: a :class:`~ompl_lqr.model.robot.RobotModel` or any ``System`` (nx, nu, f, jacobians).
    planned: ``"base"`` (robots: 12 base states, arm locked), ``"all"``, or state indices.
    bounds: (low, high), each (d,), the sampling box of the planned states.
    x_fixed: the full state the unplanned coordinates are held at (robot: the arm configuration).
    u_limits: (low, high) on the planned inputs (robot default: its actuator limits); None = none.
    cache_size: how many per-state LQR lookups are kept.
    settings: the LQR settings, :data:`SETTINGS` (``dt``, ``steer_steps``, ``Q``, ``R``,
        ``reach_tolerance``, ``metric``, ``attitude_bin``, ``steer_model``, ``connect_steps``),
        defaults and ranges in :data:`~.parameters.PARAMETERS` (docs/planning.md lists them).
    """

    def __init__(self, system, *, planned="base", bounds, x_fixed=None, u_limits="default",
                 cache_size: int = 50_000, **settings):
        self.system = system
        full_nx, full_nu = int(system.nx), int(system.nu)
        x_fixed = np.zeros(full_nx) if x_fixed is None else as_array(x_fixed, "x_fixed", (full_nx,))
        u_fixed = np.zeros(full_nu)
        states, inputs, self.dynamics = self._choose_dynamics(system, planned, x_fixed, u_fixed)
        self.state_map = StateMap(states, inputs, x_fixed, u_fixed)
        m = self.state_map         # its index and held arrays, under the names callers use
        self.planned, self.inputs, self.x_fixed, self.u_fixed = m.states, m.inputs, m.x_fixed, m.u_fixed
        self.full_nx, self.full_nu = m.full_nx, m.full_nu
        d, m = self.planned.size, self.inputs.size
        self.nx, self.nu = d, m
        low, high = bounds if bounds is not None else (None, None)
        self.low = as_array(low, "bounds.low", (d,))
        self.high = as_array(high, "bounds.high", (d,))
        if np.any(self.high <= self.low):
            raise InputError("bounds", (self.low.tolist(), self.high.tolist()), "every high must exceed its low")
        self.attitude_indices, self.rate_indices = self._attitude_and_rates(system)
        self.attitude_form = getattr(getattr(system, "layout", None), "attitude_form", "euler")
        self.goal_point = None
        self._configure(**{**parameters.defaults("space"), **settings})
        self.u_low, self.u_high = self._input_limits(system, u_limits)
        self.lqr_cache = LQRCache(self, cache_size)
        self._ompl_space = None

    # ------------------------------------------------------------------ set-up helpers
    def _choose_dynamics(self, system, planned, x_fixed, u_fixed):
        layout = getattr(system, "layout", None)
        everything = np.arange(system.nx), np.arange(system.nu)
        if isinstance(planned, str):
            if planned == "all":
                return (*everything, batched_dynamics(system))
            if planned == "base":
                if layout is None or not hasattr(system, "pin_model"):
                    raise InputError("planned", planned, "'base' needs a robot model; use 'all' or indices")
                joints = x_fixed[layout.joints]
                return layout.base_states, layout.base_inputs, LockedArmBase(system, joints)
            raise InputError("planned", planned, "must be 'base', 'all' or a list of state indices")
        idx = np.asarray(planned, dtype=int).ravel()
        if idx.size == 0 or idx.min() < 0 or idx.max() >= system.nx or np.unique(idx).size != idx.size:
            raise InputError("planned", planned, f"indices must be distinct and in [0, {system.nx})")
        if idx.size == system.nx and np.all(idx == np.arange(system.nx)):
            return (*everything, batched_dynamics(system))
        inputs = layout.base_inputs if layout is not None and np.array_equal(idx, layout.base_states) \
            else np.arange(system.nu)
        return idx, inputs, ProjectedSystem(system, idx, inputs, x_fixed, u_fixed)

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

    def _configure(self, **settings) -> None:
        """Validate (:data:`~.parameters.PARAMETERS`) and set the given LQR settings."""
        values = parameters.check("space", settings, "an LQRSpace setting")
        for key, value in values.items():
            if key in ("Q", "R"):
                n = self.nx if key == "Q" else self.nu
                value = np.eye(n) if value is None else check_symmetric_psd(_weight(value, n, key), key, strict=key == "R")
            setattr(self, key, value)

    def replace(self, **settings) -> "LQRSpace":
        """A copy with other LQR settings (:data:`SETTINGS`) sharing the model, bounds and the owned
        OMPL space (so it plans on the same SpaceInformation); its LQR cache starts empty."""
        self.ompl_space()  # built before the copy, so both share it
        other = copy.copy(self)
        other._configure(**settings)
        other.lqr_cache = LQRCache(other, self.lqr_cache.size)
        return other

    def settings(self) -> dict:
        """The LQR settings as reported by ``LQRRRTstar.parameters()``: Q and R as their diagonals,
        ``connect_steps`` as the budget in use (:attr:`connect_budget`)."""
        out = {key: getattr(self, key) for key in SETTINGS}
        out.update(Q=np.diag(self.Q).tolist(), R=np.diag(self.R).tolist(), connect_steps=self.connect_budget)
        return out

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
        return self.state_map.embed(xs)

    def embed_inputs(self, us) -> np.ndarray:
        return self.state_map.embed_inputs(us)

    def project(self, x_full) -> np.ndarray:
        """Full state(s) -> planned coordinates."""
        return self.state_map.project(x_full)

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
        """(cache key, linearisation point) of the LQR for target ``x`` (:class:`~.local_lqr.LQRCache`)."""
        return self.lqr_cache.operating_point(x)

    def entry(self, i: int) -> LinearEntry:
        return self.lqr_cache.entries[i]

    def is_entry(self, local: LocalLQR) -> bool:
        """True when ``local`` uses one of this space's cached linear models (its S is shared)."""
        return 0 <= local.entry < len(self.lqr_cache.entries) and self.entry(local.entry).S is local.S

    @property
    def linearizations(self) -> int:
        """How many linear models (linearisation + dlqr) the cache has built."""
        return self.lqr_cache.linearizations

    def local(self, x) -> LocalLQR:
        """(S, s, c, K) of the LQR for target ``x`` (about its operating point, u = 0), cached per
        state and per operating point (:meth:`operating_point`)."""
        return self.lqr_cache.local(x)

    def cost_to_go(self, nodes, target, local: LocalLQR | None = None, about=None) -> np.ndarray:
        """(n,) V_target(node) for nodes (n, d): the LQR cost of steering each node to ``target``
        (``fixed_time``: the min over the allowed horizons of the fixed-final-state cost about
        ``about``, :func:`~.fixed_time_steer.min_cost`)."""
        nodes = np.atleast_2d(np.asarray(nodes, float))
        loc = self.local(target) if local is None else local
        if self.steer_model == "fixed_time":
            return fixed_time_steer.min_cost(self, nodes, target, loc.entry, about)
        if kernels.ENABLED:    # the same expression, compiled (no temporaries)
            out = np.empty(nodes.shape[0])
            kernels.metric_to(nodes, loc.x, loc.S, loc.s, float(loc.c), out)
            return out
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

    # ------------------------------------------------------------------ steering (:mod:`.steering`)
    def rk4_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        return steering.rk4(self, X, U)

    @property
    def divergence_limit(self) -> float:
        return steering.divergence_limit(self)

    def diverging(self, X: np.ndarray) -> np.ndarray:
        return steering.diverging(self, X)

    def steer_batch(self, X0, targets, K, S, max_steps: int | None = None) -> SteerBatch:
        return steering.steer_nonlinear(self, X0, targets, K, S, max_steps)

    def steer_linear(self, X0, targets, entries, max_steps: int | None = None) -> SteerBatch:
        return steering.steer_linear(self, X0, targets, entries, max_steps)

    def steer_many(self, X0, targets, locals_, max_steps: int | None = None, about=None) -> SteerBatch:
        return steering.steer_many(self, X0, targets, locals_, max_steps, about)

    def steer_entries(self, X0, targets, entries, max_steps: int | None = None, about=None):
        return steering.steer_entries(self, X0, targets, entries, max_steps, about)

    def steer(self, x_from, x_to, max_steps: int | None = None) -> Steer:
        return steering.steer(self, x_from, x_to, max_steps)

    def track_nonlinear(self, x0, targets, steps) -> tuple[np.ndarray, np.ndarray]:
        return steering.track_nonlinear(self, x0, targets, steps)

    def follow_nonlinear(self, states, controls, gains) -> tuple[np.ndarray, np.ndarray]:
        return steering.follow_nonlinear(self, states, controls, gains)

    def edge_cost(self, states, controls, target) -> float:
        return steering.edge_cost(self, states, controls, target)


def _weight(value, n: int, field: str) -> np.ndarray:
    arr = as_array(value, field)
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    if arr.shape == (n,):
        return np.diag(arr)
    return as_array(arr, field, (n, n))
