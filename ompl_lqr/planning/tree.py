"""LQR-RRT*'s tree: preallocated numpy arrays grown by doubling, one row per node.

Per node: its state ``X``, ``parent`` (-1 at the root), cost-to-come ``cost``, the LQR about it
(``S``, ``K``, cache ``entry``), the target its edge was steered towards (``edge_target``; the node
itself unless the extension was cut), goal status (``at_goal``, ``goal_distance``), and the edge
from its parent (``edges[i]`` = (states (k+1, d), controls (k, nu))), and its arrival ``step``
(steps of ``dt`` from the root, which arrives at ``t0``: :meth:`time`; integers, so a rewire's
shift is exact). Children lists make a rewire's cost and arrival update one walk over the moved
subtree.
"""
from __future__ import annotations

import numpy as np

from . import fixed_time_steer, kernels

ARRAYS = ("X", "parent", "cost", "S", "K", "entry", "edge_target", "at_goal", "goal_distance", "step")


class Tree:
    """The nodes of one planner run in ``d`` planned states and ``m`` inputs, edges stepped at
    ``dt`` from a root arriving at ``t0``."""

    def __init__(self, d: int, m: int, capacity: int = 1024, dt: float = 1.0, t0: float = 0.0):
        self.d, self.m = int(d), int(m)
        self.dt, self.t0 = float(dt), float(t0)
        cap = int(capacity)
        self.X = np.empty((cap, d))
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.cost = np.empty(cap)
        self.S = np.empty((cap, d, d))
        self.K = np.empty((cap, m, d))
        self.entry = np.full(cap, -1, dtype=np.int64)
        self.edge_target = np.empty((cap, d))   # the target each node's edge was steered towards
        self.at_goal = np.zeros(cap, bool)
        self.goal_distance = np.full(cap, np.inf)
        self.step = np.zeros(cap, dtype=np.int64)   # arrival: steps of dt after the root
        self.edges: list = []          # per node: (states (k+1, d), controls (k, nu)) from its parent
        self.children: list = []
        self.n = 0
        self._metric_rows: dict = {}   # entry -> (X'SX per node, rows filled) for metric_to_all

    @property
    def capacity(self) -> int:
        return self.X.shape[0]

    def _grow(self) -> None:
        cap = 2 * self.capacity
        for name in ARRAYS:
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, x, parent: int, cost: float, local, edge, target=None) -> int:
        """Append a node (its LQR ``local``, the ``edge`` from ``parent``); returns its index."""
        if self.n == self.capacity:
            self._grow()
        i = self.n
        self.X[i], self.parent[i], self.cost[i] = x, parent, cost
        self.S[i], self.K[i], self.entry[i] = local.S, local.K, local.entry
        self.edge_target[i] = x if target is None else target
        self.at_goal[i], self.goal_distance[i] = False, np.inf
        self.step[i] = self.step[parent] + len(edge[1]) if parent >= 0 else 0
        self.edges.append(edge)
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def reparent(self, j: int, parent: int, edge, cost: float) -> None:
        """Node j now hangs from ``parent`` through ``edge`` (steered to j itself) at cost-to-come
        ``cost``; its subtree's costs and arrival steps shift by the same amounts."""
        self.children[self.parent[j]].remove(j)
        self.parent[j] = parent
        self.children[parent].append(j)
        self.edges[j] = edge
        self.edge_target[j] = self.X[j]
        delta = cost - self.cost[j]
        shift = self.step[parent] + len(edge[1]) - self.step[j]
        stack = [j]
        while stack:
            k = stack.pop()
            self.cost[k] += delta
            self.step[k] += shift
            stack.extend(self.children[k])
        # j's cost exactly (c + (x - c) need not round to x): a later steer along the same edge
        # then ties with it exactly, whatever the rounding of the steer's arithmetic
        self.cost[j] = cost

    def time(self, i):
        """Arrival time(s) [s] of node(s) ``i``: t0 + dt x step."""
        return self.t0 + self.dt * self.step[i]

    def metric_to_all(self, x, local, space, about=None) -> np.ndarray:
        """(n,) V_x(node) for every node, ``local`` the LQR about x (``fixed_time`` steering: the
        fixed-final-state metric about ``about``, :func:`~.fixed_time_steer.metric_to_all`). With a shared (cached) S,
        expanded as 1/2 X'SX - X (S x) + 1/2 x'Sx with X'SX kept per cache entry and extended only
        by the nodes added since: one (n, d) mat-vec over the node array every entry shares (hot in
        the cache) instead of an (n, d, d) product or a per-entry copy of X S."""
        n = self.n
        if space.steer_model == "fixed_time":
            return fixed_time_steer.metric_to_all(self, x, local, space, about)
        if not space.is_entry(local) or space.metric == "sample":  # per-sample S, or an LQR of another space
            return space.cost_to_go(self.X[:n], x, local)
        q, done = self._metric_rows.get(local.entry, (None, 0))
        if q is None or q.shape[0] < n:
            q2 = np.empty(self.capacity)
            if q is not None:
                q2[:done] = q[:done]
            q = q2
        self._metric_rows[local.entry] = (q, n)
        x = np.asarray(x, float)
        if kernels.ENABLED:   # the same expression in one compiled pass (:func:`.kernels.metric_rows`)
            V = np.empty(n)
            kernels.metric_rows(self.X, local.S, q, done, n, x, V)
            return V
        if done < n:
            q[done:n] = np.einsum("ni,ni->n", self.X[done:n] @ local.S, self.X[done:n])
        b = local.S @ x
        return 0.5 * q[:n] - self.X[:n] @ b + 0.5 * (x @ b)

    def ancestors(self, nodes, generations: int) -> np.ndarray:
        """The distinct parents, grandparents, ... (up to ``generations``) of ``nodes``."""
        out, front = [], np.asarray(nodes, dtype=np.int64)
        for _ in range(int(generations)):
            front = self.parent[front]
            front = np.unique(front[front >= 0])
            if front.size == 0:
                break
            out.append(front)
        return np.unique(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)

    def path(self, i: int) -> list[int]:
        """Node indices root -> i."""
        chain = []
        while i >= 0:
            chain.append(i)
            i = int(self.parent[i])
        return chain[::-1]

    def dense_path(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The edges root -> node i joined: states (N+1, d), controls (N, nu)."""
        chain = self.path(i)
        xs = [self.X[chain[0]][None]]
        us = [np.zeros((0, self.m))]
        for j in chain[1:]:
            ex, eu = self.edges[j]
            xs.append(ex[1:])
            us.append(eu)
        return np.vstack(xs), np.vstack(us)

    def best_goal_node(self) -> int:
        """The cheapest node in the goal set, or -1."""
        idx = np.flatnonzero(self.at_goal[: self.n])
        return int(idx[np.argmin(self.cost[idx])]) if idx.size else -1

    def best_goal_cost(self) -> float:
        b = self.best_goal_node()
        return float(self.cost[b]) if b >= 0 else float("inf")

    def arrays(self) -> dict:
        """The tree as arrays: states (n, d), parent (n,) (-1 at the root), cost (n,), at_goal (n,),
        time (n,) (arrival)."""
        n = self.n
        return {"states": self.X[:n].copy(), "parent": self.parent[:n].copy(), "cost": self.cost[:n].copy(),
                "at_goal": self.at_goal[:n].copy(), "time": self.time(np.arange(n))}
