"""LQR-RRT* (the paper's seven components) as an OMPL planner written in Python.

Each component is its own method: :meth:`LQRRRTstar.sample` (random sampling with goal bias),
:meth:`nearest` (argmin of the LQR cost-to-go about the sample), :meth:`extend` (LQR steer,
truncated at the step budget and at the first collision), :meth:`near` (the nodes within
gamma (log n / n)^(1/n_x) in the LQR metric, or the k nearest), :meth:`choose_parent` (lowest
cost-to-come through an LQR steering that reaches the new node), :meth:`collision_free` (every
steered trajectory, at a resolution finer than the smallest keep-out) and :meth:`rewire`.

The tree lives in preallocated numpy arrays grown by doubling; nearest/near are one vectorised
expression over all nodes, and all candidate parents (and all rewiring candidates) are steered in
one vectorised rollout.

OMPL 2.0.1 limits (notes): ``params()``/progress properties cannot be declared from Python, so the
parameters are Python properties plus :meth:`parameters`, progress is :meth:`progress`; the tree is
:meth:`tree` / :meth:`fill_planner_data` (``getPlannerData`` must not be overridden).
"""
from __future__ import annotations

import math
import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..errors import InputError, OmplLqrError
from ..trajectory import Trajectory
from .space import LQRSpace
from .validity import PositionChecker


class LQRRRTstar(ob.Planner):
    """LQR-RRT* on an :class:`LQRSpace`, collision checks by a :class:`PositionChecker`.

    Parameters: ``goal_bias`` (probability of sampling the goal), ``gamma`` (near radius constant
    in the LQR metric; None uses the k-nearest rule), ``k_nearest`` (fixed k; None with gamma None
    gives k = ceil(e (1 + 1/n_x) log n)), ``max_near`` (cap on the near set), ``max_candidates``
    (how many near nodes, best estimate first, are actually steered in choose-parent/rewire),
    ``seed`` (numpy sampling; reset by :meth:`clear`), ``stop_on_first`` (return at the first exact
    solution instead of improving until the termination condition).
    """

    def __init__(self, si, space: LQRSpace, checker: PositionChecker, *, goal_bias: float = 0.05,
                 gamma: float | None = None, k_nearest: int | None = None, max_near: int = 30,
                 max_candidates: int = 10, seed: int = 0, stop_on_first: bool = False,
                 attitude_band: float | None = 0.3, sample_rates: bool = False, connect_goal: bool = True, verify_nonlinear: bool = True,
                 interpolated_attitude: float = 0.5, max_attitude_step: float | None = None,
                 name: str = "LQRRRTstar"):
        super().__init__(si, name)
        self.space, self.checker = space, checker
        self.goal_bias = goal_bias
        self.gamma = gamma
        self.k_nearest = k_nearest
        self.max_near = max_near
        self.max_candidates = max_candidates
        self.seed = seed
        self.stop_on_first = bool(stop_on_first)
        if attitude_band is not None and not (np.isfinite(attitude_band) and attitude_band > 0):
            raise InputError("attitude_band", attitude_band, "must be a positive angle in rad (or None)")
        self.attitude_band = attitude_band
        self.sample_rates = bool(sample_rates)
        self.connect_goal = bool(connect_goal)
        self.verify_nonlinear = bool(verify_nonlinear)
        if not 0.0 <= float(interpolated_attitude) <= 1.0:
            raise InputError("interpolated_attitude", interpolated_attitude, "must be a probability in [0, 1]")
        self.interpolated_attitude = float(interpolated_attitude)
        if max_attitude_step is not None and not (np.isfinite(max_attitude_step) and max_attitude_step > 0):
            raise InputError("max_attitude_step", max_attitude_step, "must be a positive angle in rad (or None)")
        self.max_attitude_step = None if max_attitude_step is None else float(max_attitude_step)
        self.goal_steps_factor = 3
        self._reset()

    # ------------------------------------------------------------------ parameters
    @property
    def goal_bias(self) -> float:
        return self._goal_bias

    @goal_bias.setter
    def goal_bias(self, value: float) -> None:
        if not 0.0 <= float(value) <= 1.0:
            raise InputError("goal_bias", value, "must be a probability in [0, 1]")
        self._goal_bias = float(value)

    @property
    def gamma(self) -> float | None:
        return self._gamma

    @gamma.setter
    def gamma(self, value) -> None:
        if value is not None and not (np.isfinite(value) and value > 0):
            raise InputError("gamma", value, "must be a positive number (or None for k-nearest)")
        self._gamma = None if value is None else float(value)

    @property
    def k_nearest(self) -> int | None:
        return self._k_nearest

    @k_nearest.setter
    def k_nearest(self, value) -> None:
        if value is not None and int(value) < 1:
            raise InputError("k_nearest", value, "must be >= 1 (or None)")
        self._k_nearest = None if value is None else int(value)

    @property
    def max_near(self) -> int:
        return self._max_near

    @max_near.setter
    def max_near(self, value) -> None:
        if int(value) < 1:
            raise InputError("max_near", value, "must be >= 1")
        self._max_near = int(value)

    @property
    def max_candidates(self) -> int:
        return self._max_candidates

    @max_candidates.setter
    def max_candidates(self, value) -> None:
        if int(value) < 1:
            raise InputError("max_candidates", value, "must be >= 1")
        self._max_candidates = int(value)

    @property
    def seed(self) -> int:
        return self._seed

    @seed.setter
    def seed(self, value) -> None:
        self._seed = int(value)
        self.rng = np.random.default_rng(self._seed)

    def parameters(self) -> dict:
        """Every tunable, with the space's (dt, steer_steps, Q, R) — OMPL's params() stand-in."""
        sp = self.space
        return {"goal_bias": self.goal_bias, "gamma": self.gamma, "k_nearest": self.k_nearest,
                "max_near": self.max_near, "max_candidates": self.max_candidates, "seed": self.seed,
                "stop_on_first": self.stop_on_first, "dt": sp.dt, "steer_steps": sp.steer_steps,
                "reach_tolerance": sp.reach_tolerance, "Q": np.diag(sp.Q).tolist(), "R": np.diag(sp.R).tolist(),
                "attitude_band": self.attitude_band, "sample_rates": self.sample_rates, "connect_goal": self.connect_goal,
                "verify_nonlinear": self.verify_nonlinear, "interpolated_attitude": self.interpolated_attitude,
                "max_attitude_step": self.max_attitude_step, "metric": sp.metric, "steer_model": sp.steer_model,
                "attitude_bin": sp.attitude_bin, "connect_steps": sp.connect_budget}

    def progress(self) -> dict:
        """OMPL's progress properties stand-in: iterations, nodes, best cost, solutions, timings."""
        return {"iterations": self.iterations, "nodes": self.n, "best_cost": self.best_cost,
                "solutions": self.solutions_found, "first_solution_time": self.first_solution_time,
                "rewires": self.rewires, "linearizations": self.space.linearizations,
                "goal_connections": self.goal_connections,
                "rejected_solutions": self.rejected_solutions, "nonlinear_check": self.nonlinear_check}

    # ------------------------------------------------------------------ tree storage
    def _reset(self) -> None:
        d, m = self.space.nx, self.space.nu
        cap = 1024
        self.X = np.empty((cap, d))
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.cost = np.empty(cap)
        self.S = np.empty((cap, d, d))
        self.K = np.empty((cap, m, d))
        self.entry = np.full(cap, -1, dtype=np.int64)
        self.edge_target = np.empty((cap, d))   # the target each node's edge was steered towards
        self.at_goal = np.zeros(cap, bool)
        self.goal_distance = np.full(cap, np.inf)
        self.edges: list = []          # per node: (states (k+1, d), controls (k, nu)) from its parent
        self.children: list = []
        self.n = 0
        self.iterations = 0
        self.rewires = 0
        self.solutions_found = 0
        self.goal_connections = 0
        self.rejected_solutions = 0
        self.nonlinear_check = None
        self._last_V = None
        self._metric_rows: dict = {}   # entry -> (X S rows, X'SX, rows filled) for metric_to_all
        self._box = (self.space.low, self.space.high)
        self.best_cost = math.inf
        self.best_node = -1
        self.first_solution_time = None
        self._keep_states: list = []   # OMPL states referenced by reported paths / planner data
        self._goal_x = None
        self._turn = None              # (p_start, p_goal, att_start, att_goal) when the attitudes differ
        self.rng = np.random.default_rng(self._seed)

    def clear(self) -> None:
        """Forget the tree and restart the sampler from ``seed`` (SimpleSetup.clear, Benchmark)."""
        super().clear()
        self._reset()

    def _grow(self) -> None:
        cap = 2 * self.X.shape[0]
        for name in ("X", "parent", "cost", "S", "K", "entry", "edge_target", "at_goal", "goal_distance"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def _add_node(self, x, parent: int, cost: float, local, edge, target=None) -> int:
        if self.n == self.X.shape[0]:
            self._grow()
        i = self.n
        self.X[i], self.parent[i], self.cost[i] = x, parent, cost
        self.S[i], self.K[i], self.entry[i] = local.S, local.K, local.entry
        self.edge_target[i] = x if target is None else target
        self.at_goal[i], self.goal_distance[i] = False, np.inf
        self.edges.append(edge)
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def tree(self) -> dict:
        """The tree as arrays: states (n, d), parent (n,) (-1 at the root), cost (n,), at_goal (n,)."""
        n = self.n
        return {"states": self.X[:n].copy(), "parent": self.parent[:n].copy(), "cost": self.cost[:n].copy(),
                "at_goal": self.at_goal[:n].copy()}

    # ------------------------------------------------------------------ the seven components
    def sample(self) -> np.ndarray:
        """Random sampling: the goal with probability goal_bias, else uniform in the sampling box
        (the bounds, attitude within ``attitude_band`` of the start/goal attitudes)."""
        if self._goal_x is not None and self.rng.random() < self.goal_bias:
            return self._goal_x.copy()
        x = self.rng.uniform(*self._box)
        if self._turn is not None and self.rng.random() < self.interpolated_attitude:
            x[self.space.attitude_indices] = self._interpolated_attitude(x)
        if not self.sample_rates:  # rest targets: equilibria, so an LQR steer can reach them
            x[self.space.rate_indices] = 0.0
        return x

    def _interpolated_attitude(self, x) -> np.ndarray:
        """The start->goal attitude interpolated at the sample position's progress along the
        start->goal segment, +- ``attitude_band`` (a turn is then spread along the leg, so nodes
        near the goal are near its attitude and the torque-limited connections can reach it)."""
        p0, p1, a0, a1 = self._turn
        pos = self.checker.position_indices
        d = p1 - p0
        lam = float(np.clip((x[pos] - p0) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
        band = self.attitude_band
        att = a0 + lam * (a1 - a0) + self.rng.uniform(-band, band, a0.size)
        idx = self.space.attitude_indices
        return np.clip(att, self.space.low[idx], self.space.high[idx])

    def _setup_turn(self) -> None:
        """Interpolated-attitude sampling is used when the start and goal attitudes differ by more
        than the band (otherwise the plain band already covers the way)."""
        self._turn = None
        idx, pos = self.space.attitude_indices, self.checker.position_indices
        if self._goal_x is None or self.attitude_band is None or idx.size == 0 or self.interpolated_attitude == 0:
            return
        a0, a1 = self.X[0][idx], self._goal_x[idx]
        if np.max(np.abs(a1 - a0)) > self.attitude_band:
            self._turn = (self.X[0][pos].copy(), self._goal_x[pos].copy(), a0.copy(), a1.copy())

    def nearest(self, x_rand, local) -> int:
        """argmin over all nodes of the LQR cost-to-go to x_rand (one vectorised evaluation)."""
        V = self.metric_to_all(x_rand, local)
        self._last_V = (x_rand.tobytes(), local.entry, self.n, V)   # near() reuses it when x_new = x_rand
        return int(np.argmin(V))

    def extend(self, i_near: int, x_rand, local, max_steps: int | None = None):
        """LQR steer from node i_near towards x_rand (step budget), cut before the first collision.
        On the linear closed loop the target is first pulled towards the node so the inputs stay
        inside their limits (they scale with the offset). Returns (states, controls, reached,
        cost, target) or None when not even one step is free."""
        sp, x0 = self.space, self.X[i_near]
        target = x_rand
        if self.max_attitude_step is not None and sp.attitude_indices.size:
            turn = float(np.max(np.abs(target[sp.attitude_indices] - x0[sp.attitude_indices])))
            if turn > self.max_attitude_step:   # the linear edge model holds for small turns only
                target = x0 + (self.max_attitude_step / turn) * (target - x0)
                local = sp.local(target)
        if sp.steer_model == "linear":
            for _ in range(2):  # the pulled-in target may fall in another attitude cell: recheck once
                out = sp.steer_many(x0[None], target[None], local, max_steps)
                if out.within_limits[0]:
                    break
                alpha = _limit_scale(out.controls[0], sp.u_low, sp.u_high)
                target = x0 + alpha * (target - x0)
                local = sp.local(target)
            else:
                out = sp.steer_many(x0[None], target[None], local, max_steps)
                if not out.within_limits[0]:
                    return None
        else:
            out = sp.steer_many(x0[None], target[None], local, max_steps)
        states, controls = out.trajectory(0)
        first = int(self.checker.first_collision(states))
        if first <= 0:
            return None
        full = first == states.shape[0] - 1
        states, controls = states[: first + 1].copy(), controls[:first].copy()
        return states, controls, bool(out.reached[0]) and full, sp.edge_cost(states, controls, target), target

    def metric_to_all(self, x, local) -> np.ndarray:
        """(n,) V_x(node) for every node. With a shared (cached) S, expanded as
        1/2 X'SX - x'S X + 1/2 x'Sx with Y = X S and X'SX kept per cache entry and extended only
        by the nodes added since: one (n, d) mat-vec instead of an (n, d, d) product."""
        n = self.n
        shared = 0 <= local.entry < len(self.space._entries) and self.space.entry(local.entry).S is local.S
        if not shared or self.space.metric == "sample":  # per-sample S, or an LQR of another space
            return self.space.cost_to_go(self.X[:n], x, local)
        Y, q, done = self._metric_rows.get(local.entry, (None, None, 0))
        if Y is None or Y.shape[0] < n:
            cap = self.X.shape[0]
            Y2, q2 = np.empty((cap, self.space.nx)), np.empty(cap)
            if Y is not None:
                Y2[:done], q2[:done] = Y[:done], q[:done]
            Y, q = Y2, q2
        if done < n:
            Y[done:n] = self.X[done:n] @ local.S
            q[done:n] = np.einsum("ni,ni->n", Y[done:n], self.X[done:n])
        self._metric_rows[local.entry] = (Y, q, n)
        x = np.asarray(x, float)
        return 0.5 * q[:n] - Y[:n] @ x + 0.5 * (x @ local.S @ x)

    def near(self, x_new, local) -> np.ndarray:
        """Near nodes: V_new(x') <= gamma (log n / n)^(1/n_x), or the k nearest; at most max_near."""
        n = self.n
        last = getattr(self, "_last_V", None)
        if last is not None and last[0] == np.asarray(x_new, float).tobytes() and last[1] == local.entry and last[2] == n:
            V = last[3]
        else:
            V = self.metric_to_all(x_new, local)
        if self.gamma is not None:
            radius = self.gamma * (math.log(n + 1) / (n + 1)) ** (1.0 / self.space.nx)
            idx = np.flatnonzero(V <= radius)
        else:
            k = self.k_nearest or int(math.ceil(math.e * (1.0 + 1.0 / self.space.nx) * math.log(n + 1)))
            k = min(k, n)
            idx = np.argpartition(V, k - 1)[:k] if k < n else np.arange(n)
        if idx.size > self.max_near:
            idx = idx[np.argpartition(V[idx], self.max_near - 1)[: self.max_near]]
        return idx

    def choose_parent(self, x_new, local, near: np.ndarray, fallback):
        """Lowest cost-to-come through an LQR steering that reaches x_new (inside the input limits)
        and is collision-free; all candidates steered in one batch. ``fallback`` = (i_near, states,
        controls, cost): the extension edge itself (always valid). Returns (parent, edge_cost,
        states, controls)."""
        i_near, fb_states, fb_controls, fb_cost = fallback
        best = (i_near, fb_cost, fb_states, fb_controls)
        cand = near[near != i_near]
        if cand.size:
            est = self.cost[cand] + self.space.cost_to_go(self.X[cand], x_new, local)
            cand = cand[np.argsort(est)[: self.max_candidates]]
            cand = cand[self.cost[cand] < self.cost[i_near] + best[1]]
        if cand.size == 0:
            return best
        m = cand.size
        out = self.space.steer_many(self.X[cand], np.repeat(x_new[None], m, 0), local, self.space.connect_budget)
        ok = out.feasible()
        total = np.where(ok, self.cost[cand] + out.cost, np.inf)
        order = np.argsort(total)
        for j in order[:3]:  # collision-check the cheapest few only (most are never needed)
            if not np.isfinite(total[j]) or total[j] >= self.cost[i_near] + best[1]:
                break
            xs, us = out.trajectory(int(j))
            if self.collision_free(xs[None])[0]:
                return int(cand[j]), float(out.cost[j]), xs.copy(), us.copy()
        return best

    def collision_free(self, states) -> np.ndarray:
        """(m,) collision check of steered trajectories (m, N+1, d) at the checker's resolution."""
        return self.checker.trajectories_free(states)

    def rewire(self, i_new: int, near: np.ndarray) -> int:
        """Reconnect near nodes through the new node when its LQR steering to them is cheaper."""
        cand = near[(near != self.parent[i_new]) & (near != i_new)]
        if cand.size == 0:
            return 0
        x_new, c_new = self.X[i_new], self.cost[i_new]
        est = c_new + LQRSpace.cost_to_go_each(x_new, self.X[cand], self.S[cand])
        gain = self.cost[cand] - est
        cand = cand[gain > 0]
        if cand.size == 0:
            return 0
        cand = cand[np.argsort(-gain[gain > 0])[: self.max_candidates]]
        m = cand.size
        locs = [self.space.local(x) for x in self.X[cand]]
        out = self.space.steer_many(np.repeat(x_new[None], m, 0), self.X[cand], locs, self.space.connect_budget)
        new_cost = c_new + out.cost
        better = out.feasible() & (new_cost < self.cost[cand])
        if not better.any():
            return 0
        better &= self.collision_free(out.states)
        count = 0
        for k in np.flatnonzero(better):
            j = int(cand[k])
            if new_cost[k] >= self.cost[j]:
                continue
            xs, us = out.trajectory(k)
            self.children[self.parent[j]].remove(j)
            self.parent[j] = i_new
            self.children[i_new].append(j)
            self.edges[j] = (xs.copy(), us.copy())
            self.edge_target[j] = self.X[j]
            self._shift_subtree(j, new_cost[k] - self.cost[j])
            count += 1
        self.rewires += count
        return count

    def _shift_subtree(self, root: int, delta: float) -> None:
        stack = [root]
        while stack:
            j = stack.pop()
            self.cost[j] += delta
            stack.extend(self.children[j])

    # ------------------------------------------------------------------ one iteration
    def iterate(self) -> bool:
        """One LQR-RRT* iteration; True when a node was added."""
        self.iterations += 1
        x_rand = self.sample()
        try:
            loc_rand = self.space.local(x_rand)
        except OmplLqrError:
            return False  # the model is not stabilisable there (e.g. near the Euler singularity)
        i_near = self.nearest(x_rand, loc_rand)
        to_goal = self._goal_x is not None and np.array_equal(x_rand, self._goal_x)
        # towards the goal, a longer budget so the closed loop can actually arrive
        budget = self.goal_steps_factor * self.space.steer_steps if to_goal else None
        ext = self.extend(i_near, x_rand, loc_rand, budget)
        if ext is None:
            return False
        states, controls, reached, ext_cost, target = ext
        x_new = states[-1]
        try:
            loc_new = self.space.local(x_new)
        except OmplLqrError:
            return False
        near = self.near(x_new, loc_new)
        parent, edge_cost, xs, us = self.choose_parent(x_new, loc_new, near, (i_near, states, controls, ext_cost))
        edge_target = target if (parent == i_near and xs is states) else x_new
        i_new = self._add_node(x_new, parent, self.cost[parent] + edge_cost, loc_new, (xs, us), edge_target)
        self.rewire(i_new, near)
        self._check_goal(i_new)
        if self.connect_goal and not self.at_goal[i_new]:
            self.connect_to_goal(i_new)
        return True

    def connect_to_goal(self, i: int) -> int:
        """Try the direct LQR steer node i -> goal; add a goal node when it is feasible,
        collision-free and beats the best solution. Returns the new node or -1."""
        if self._goal_x is None or self._goal_loc is None:
            return -1
        out = self.space.steer_many(self.X[i][None], self._goal_x[None], self._goal_loc, self.space.connect_budget)
        total = self.cost[i] + float(out.cost[0])
        if not out.feasible()[0] or total >= self._best_goal_cost():
            return -1
        xs, us = out.trajectory(0)
        if not self.collision_free(xs[None])[0]:
            return -1
        j = self._add_node(self._goal_x.copy(), i, total, self._goal_loc, (xs.copy(), us.copy()))
        self._check_goal(j)
        self.goal_connections += 1
        return j

    def _improved_solution(self, reported: float) -> int:
        """The cheapest goal node below ``reported`` whose flight passes :meth:`flight_ok` (goal
        nodes that fail are dropped from the goal set), or -1."""
        while True:
            b = self._best_goal_node()
            if b < 0 or self.cost[b] >= reported - 1e-12:
                return -1
            if self.flight_ok(b):
                return b
            self.at_goal[b] = False
            self.rejected_solutions += 1

    def flight_ok(self, i: int) -> bool:
        """With linear steering and ``verify_nonlinear``: node i's path flown on the nonlinear model
        (:meth:`check_nonlinear`) is collision-free (stored in ``nonlinear_check``)."""
        if not self.verify_nonlinear or self.space.steer_model != "linear":
            return True
        check = self.check_nonlinear(i)
        if check["collision_free"]:
            self.nonlinear_check = check
        return check["collision_free"]

    def _best_goal_cost(self) -> float:
        b = self._best_goal_node()
        return float(self.cost[b]) if b >= 0 else math.inf

    # ------------------------------------------------------------------ goal
    def _goal_setup(self, goal, si) -> None:
        self._goal = goal
        self._goal_x = None
        target = getattr(goal, "target", None)
        if target is not None:
            self._goal_x = np.asarray(target, float)
        elif isinstance(goal, ob.GoalState):
            self._goal_x = self.space.to_numpy(goal.getState())
        elif isinstance(goal, ob.GoalSampleableRegion):
            s = si.allocState()
            goal.sampleGoal(s)
            self._goal_x = self.space.to_numpy(s)
        self._tmp_state = si.allocState()
        self._goal_loc = None
        if self._goal_x is not None:
            try:
                self._goal_loc = self.space.local(self._goal_x)
            except OmplLqrError:
                self._goal_loc = None

    def _check_goal(self, i: int) -> None:
        fn = getattr(self._goal, "distances", None)
        if fn is not None:
            sat, dist = fn(self.X[i][None])
            sat, dist = bool(sat[0]), float(dist[0])
        else:
            self.space.set_state(self._tmp_state, self.X[i])
            sat, dist = self._goal.isSatisfiedWithDistance(self._tmp_state)
        self.at_goal[i], self.goal_distance[i] = sat, dist

    def _best_goal_node(self) -> int:
        idx = np.flatnonzero(self.at_goal[: self.n])
        return int(idx[np.argmin(self.cost[idx])]) if idx.size else -1

    # ------------------------------------------------------------------ solution
    def node_path(self, i: int) -> list[int]:
        """Node indices root -> i."""
        chain = []
        while i >= 0:
            chain.append(i)
            i = int(self.parent[i])
        return chain[::-1]

    def dense_path(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The LQR trajectory root -> node i: states (N+1, d), controls (N, nu) at step dt."""
        chain = self.node_path(i)
        xs = [self.X[chain[0]][None]]
        us = [np.zeros((0, self.space.nu))]
        for j in chain[1:]:
            ex, eu = self.edges[j]
            xs.append(ex[1:])
            us.append(eu)
        return np.vstack(xs), np.vstack(us)

    def solution_trajectory(self, i: int | None = None) -> Trajectory:
        """The dynamically feasible LQR trajectory of the best solution (or node i), kind "planned"."""
        i = self.best_node if i is None else i
        if i is None or i < 0:
            raise OmplLqrError("no solution yet: call solve() first")
        xs, us = self.dense_path(i)
        return self.space.to_trajectory(xs, us, {"planner": self.getName(), "cost": float(self.cost[i]),
                                                 "nodes": self.node_path(i)})

    def check_nonlinear(self, i: int | None = None) -> dict:
        """Fly node i's path (default: the best) on the NONLINEAR model with each edge's LQR
        controller (u = clip(K (x - edge target)), same step counts) and compare with the planned
        (linear closed-loop) path: ``collision_free`` of the flown path, ``max_deviation`` (max state
        error norm), ``end_error`` (flown end vs node i), ``states`` (flown, (N+1, d))."""
        i = self.best_node if i is None else i
        chain = self.node_path(i)
        steps = [len(self.edges[j][1]) for j in chain[1:]]
        flown, _ = self.space.track_nonlinear(self.X[chain[0]], self.edge_target[chain[1:]], steps)
        planned, _ = self.dense_path(i)
        if len(flown) < len(planned):   # the flight diverged: rejected explicitly (no overflow on the way)
            return {"collision_free": False, "diverged": True, "max_deviation": float("inf"),
                    "end_error": float("inf"), "states": flown}
        err = np.linalg.norm(flown - planned, axis=1)
        return {"collision_free": bool(self.checker.trajectories_free(flown[None])[0]), "diverged": False,
                "max_deviation": float(err.max()), "end_error": float(err[-1]), "states": flown}

    def _path(self, si, i: int):
        xs, _ = self.dense_path(i)
        states = [self.space.new_state(si, x) for x in xs]
        self._keep_states.append(states)
        return og.PathGeometric(si, states)

    def _report(self, si, pdef, i: int, approximate: bool, difference: float) -> None:
        pdef.addSolutionPath(self._path(si, i), approximate, float(difference), self.getName())

    # ------------------------------------------------------------------ OMPL entry point
    def solve(self, ptc):
        si, pdef = self.getSpaceInformation(), self.getProblemDefinition()
        t0 = time.perf_counter()
        if self.n == 0:
            pis = self.getPlannerInputStates()
            pis.restart()
            st = pis.nextStart()
            if st is None:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            x0 = self.space.to_numpy(st)
            if not self.checker.states_free(x0[None])[0]:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            try:
                loc0 = self.space.local(x0)
            except OmplLqrError:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            self._goal_setup(pdef.getGoal(), si)
            self._add_node(x0, -1, 0.0, loc0, (x0[None].copy(), np.zeros((0, self.space.nu))))
            self._check_goal(0)
        else:
            self._goal_setup(pdef.getGoal(), si)
        anchors = [self.X[0]] + ([self._goal_x] if self._goal_x is not None else [])
        self._box = self.space.sampling_box(anchors, self.attitude_band)
        self._setup_turn()
        reported = self.best_cost
        while not ptc():
            self.iterate()
            best = self._improved_solution(reported)
            if best >= 0:
                reported = float(self.cost[best])
                self.best_node, self.best_cost = best, reported
                self.solutions_found += 1
                if self.first_solution_time is None:
                    self.first_solution_time = time.perf_counter() - t0
                self._report(si, pdef, best, False, 0.0)
                if self.stop_on_first:
                    break
        if math.isfinite(reported):
            return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)
        if self.n <= 1:
            return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)
        closest = int(np.argmin(self.goal_distance[: self.n]))
        self.best_node = closest
        self._report(si, pdef, closest, True, float(self.goal_distance[closest]))
        return ob.PlannerStatus(ob.PlannerStatus.APPROXIMATE_SOLUTION)

    # ------------------------------------------------------------------ planner data
    def fill_planner_data(self, pd) -> None:
        """Vertices (start, goal-satisfying, others) and parent->child edges into ``pd``.
        (Not named getPlannerData: overriding that aborts the process in OMPL 2.0.1.)"""
        si = self.getSpaceInformation()
        states = [self.space.new_state(si, x) for x in self.X[: self.n]]
        self._keep_states.append(states)  # PlannerDataVertex does not copy its state
        index = []
        for i, s in enumerate(states):
            v = ob.PlannerDataVertex(s)
            if i == 0:
                index.append(pd.addStartVertex(v))
            elif self.at_goal[i]:
                index.append(pd.addGoalVertex(v))
            else:
                index.append(pd.addVertex(v))
        for i in range(1, self.n):
            pd.addEdge(index[int(self.parent[i])], index[i])


def _limit_scale(controls: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """The largest alpha in (0, 1] with alpha * controls inside [low, high] (linear in the offset)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        over = np.maximum(np.where(controls > 0, controls / high, 0.0), np.where(controls < 0, controls / low, 0.0))
    worst = float(np.nanmax(over)) if over.size else 0.0
    return 1.0 if worst <= 1.0 else 0.999 / worst
