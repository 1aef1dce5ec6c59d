"""The local LQRs behind the LQR metric and the linear steering, cached.

For a target x the metric is V_x(x') = 1/2 (x' - x)' S (x' - x), S the steady-state Riccati solution
of the model linearised (u = 0, series discretisation) at an operating point chosen by the space's
``metric``: ``sample`` (x itself: the paper's "computed about the time-step which x_rand occurs"),
``attitude_grid`` (x's attitude rounded to ``attitude_bin``, at rest: one LQR per cell) or ``goal``.
One :class:`LinearEntry` (the discrete model, its LQR and the closed-loop powers the linear
steering uses) per operating point, one :class:`LocalLQR` lookup per target state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lqr import dlqr
from ..model.batched import AffineBatch
from ..model.discretize import series_discretization
from .fixed_time_steer import HorizonForms, Limits, ladder
from .linear_steer import SteerForms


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
    forms: SteerForms | None  # the closed-loop steer's quadratic forms (:mod:`.linear_steer`; None: fixed_time)
    fixed: HorizonForms | None = None   # steer_model fixed_time: the fixed-final-state forms (:mod:`.fixed_time_steer`)
    fixed_limits: Limits | None = None


class ClosedLoops:
    """The closed loops of the linear entries stacked by entry id (grown by doubling), for the
    compiled steer (:func:`.kernels.steer_batch`): ``Acl`` = A + BK, ``S``, ``stage`` = Q + K'RK,
    ``K``, ``x_op``, ``drift`` = (A - I)'."""

    NAMES = ("Acl", "S", "stage", "K", "x_op", "drift")

    def __init__(self, d: int, m: int):
        self.n = 0
        shapes = {"Acl": (d, d), "S": (d, d), "stage": (d, d), "K": (m, d), "x_op": (d,), "drift": (d, d)}
        for name in self.NAMES:
            setattr(self, name, np.empty((8,) + shapes[name]))

    def append(self, e: int, Acl, S, stage, K, x_op, drift) -> None:
        if e >= self.Acl.shape[0]:
            for name in self.NAMES:
                old = getattr(self, name)
                new = np.empty((2 * old.shape[0],) + old.shape[1:])
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        for name, value in zip(self.NAMES, (Acl, S, stage, K, x_op, drift)):
            getattr(self, name)[e] = value
        self.n = e + 1

    def arrays(self) -> tuple:
        return self.Acl, self.S, self.stage, self.K, self.x_op, self.drift


class LQRCache:
    """The :class:`LinearEntry` per operating point and the :class:`LocalLQR` per target state of
    one :class:`~.space.LQRSpace` (its model, weights, step and metric settings); at most ``size``
    state lookups are kept (oldest dropped)."""

    def __init__(self, space, size: int = 50_000):
        self.space = space
        self.size = int(size)
        self.entries: list[LinearEntry] = []
        self._entry_index: dict[bytes, int] = {}
        self._by_state: dict[bytes, LocalLQR] = {}
        self.linearizations = 0
        self._rest = None
        self.closed_loops = ClosedLoops(space.nx, space.nu)   # the linear entries' (steer_model linear)

    def operating_point(self, x) -> tuple[bytes, np.ndarray]:
        """(cache key, linearisation point) of the LQR used for target ``x`` (see the space's
        ``metric``): ``sample``: x itself; ``goal``: the goal (``goal_point``, else the held state);
        ``attitude_grid``: at rest (velocities 0) at the attitude rounded to ``attitude_bin``
        (systems without an attitude: every coordinate rounded)."""
        sp = self.space
        x = np.asarray(x, float)
        if sp.metric == "sample":
            return x.tobytes(), x
        if self._rest is None:   # the held state at rest (the space's settings do not change)
            self._rest = sp.project(sp.x_fixed).copy()
            self._rest[sp.rate_indices] = 0.0
        rest = self._rest.copy()
        if sp.metric == "goal":
            return b"goal", (sp.goal_point if sp.goal_point is not None else rest)
        if isinstance(sp.dynamics, AffineBatch):  # one linear model everywhere
            return b"affine", rest
        idx = sp.attitude_indices if sp.attitude_indices.size else np.arange(sp.nx)
        q = np.round(x[idx] / sp.attitude_bin)
        rest[idx] = q * sp.attitude_bin
        return q.astype(np.int64).tobytes(), rest

    def entry_for(self, key: bytes, x_op: np.ndarray) -> int:
        """The index of the :class:`LinearEntry` about ``x_op`` (built on the first request of ``key``)."""
        hit = self._entry_index.get(key)
        if hit is not None:
            return hit
        sp = self.space
        nx = sp.nx
        A, B = sp.dynamics.jacobians(x_op, np.zeros(sp.nu))
        Ad, Bd = series_discretization(np.asarray(A, float), np.asarray(B, float), sp.dt)
        sol = dlqr(Ad, Bd, sp.Q, sp.R)
        N = max(sp.connect_budget, sp.steer_steps)
        fixed = limits = forms = None
        if sp.steer_model == "fixed_time":   # its own forms; the closed loop's powers are not used
            fixed = HorizonForms.build(Ad, Bd, sp.Q, sp.R, x_op, ladder(N))
            limits = Limits(sp, fixed)
            N = 0
        Acl = Ad + Bd @ sol.K
        Phi = np.empty((N + 1, nx, nx))
        Phi[0] = np.eye(nx)
        for k in range(N):
            Phi[k + 1] = Acl @ Phi[k]
        KPhi = np.einsum("ij,kjl->kil", sol.K, Phi[:N])
        M = np.einsum("kji,jl,klm->kim", Phi, sol.S, Phi)
        G = np.concatenate([np.zeros((1, nx, nx)), np.cumsum(Phi[:N], axis=0)])
        if fixed is None:
            forms = SteerForms.build(Phi, G, sol.K, sol.S, sp.Q, sp.R, Ad, x_op)
            self.closed_loops.append(len(self.entries), Acl, sol.S, sp.Q + sol.K.T @ sp.R @ sol.K, sol.K, x_op,
                                     forms.drift)
        self.entries.append(LinearEntry(x_op.copy(), Ad, Bd, sol.K, sol.S, Phi, KPhi, M, G, forms, fixed, limits))
        self._entry_index[key] = len(self.entries) - 1
        self.linearizations += 1
        return len(self.entries) - 1

    def local(self, x) -> LocalLQR:
        """(S, s, c, K) of the LQR for target ``x`` (about its operating point, u = 0)."""
        x = np.asarray(x, float)
        key = x.tobytes()
        hit = self._by_state.get(key)
        if hit is not None:
            return hit
        e = self.entry_for(*self.operating_point(x))
        ent = self.entries[e]
        loc = LocalLQR(x.copy(), ent.S, np.zeros(self.space.nx), 0.0, ent.K, e)
        if len(self._by_state) >= self.size:
            self._by_state.pop(next(iter(self._by_state)))
        self._by_state[key] = loc
        return loc
