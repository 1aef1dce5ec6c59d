"""RRT*'s two tree-improving steps with LQR steers, on an :class:`~.planner.LQRRRTstar` ``p``:
:func:`choose_parent` (the new node's cheapest parent among the near nodes) and :func:`rewire` (near
nodes re-parented through the new node when that is cheaper). Both steer all candidates in one
vectorised batch and collision-check only the rows that could win, the cheapest first; among
moving keep-outs, at the times the robot is there (a rewired subtree moves in time, so it is
checked whole).
"""
from __future__ import annotations

import numpy as np

from . import fixed_time_steer, kernels
from .space import LQRSpace


def choose_parent(p, x_new, local, near: np.ndarray, fallback):
    """Lowest cost-to-come through an LQR steering that reaches x_new (inside the input limits)
    and is collision-free; all candidates steered in one batch. ``fallback`` = (i_near, states,
    controls, cost): the extension edge itself (always valid). Returns (parent, edge_cost,
    states, controls)."""
    i_near, fb_states, fb_controls, fb_cost = fallback
    best = (i_near, fb_cost, fb_states, fb_controls)
    if p.ancestors:    # Quick-RRT*: a direct edge from an ancestor can beat the chain through it
        near = np.union1d(near, p.nodes.ancestors(np.append(near, i_near), p.ancestors))
    cand = near[near != i_near]
    if cand.size:
        est = p.nodes.cost[cand] + _cost_to_new(p, cand, x_new, local)
        cand = cand[np.argsort(est)[: p.max_candidates]]
        cand = cand[p.nodes.cost[cand] < p.nodes.cost[i_near] + best[1]]
    if cand.size == 0:
        return best
    m = cand.size
    out = p.space.steer_many(p.nodes.X[cand], np.repeat(x_new[None], m, 0), local, p.space.connect_budget,
                             p._about)
    ok = out.feasible()
    total = np.where(ok, p.nodes.cost[cand] + out.cost, np.inf)
    order = np.argsort(total)
    for j in order[:3]:  # collision-check the cheapest few only (most are never needed)
        if not np.isfinite(total[j]) or total[j] >= p.nodes.cost[i_near] + best[1]:
            break
        xs, us = out.trajectory(int(j))
        if p.collision_free(xs[None], p.nodes.time(cand[j]))[0]:
            return int(cand[j]), float(out.cost[j]), xs.copy(), us.copy()
    return best


def rewire(p, i_new: int, near: np.ndarray) -> int:
    """Reconnect near nodes through the new node when its LQR steering to them is cheaper."""
    cand = near[(near != p.nodes.parent[i_new]) & (near != i_new)]
    # never an ancestor of the new node (a cycle): with near-zero edge costs (fixed_time edges
    # resting at the goal cost ~0 about it) rounding can make one look cheaper
    cand = cand[_off_branch(p.nodes, i_new, cand)]
    if cand.size == 0:
        return 0
    x_new, c_new = p.nodes.X[i_new], p.nodes.cost[i_new]
    if p.space.steer_model == "fixed_time":
        est = c_new + fixed_time_steer.min_cost(p.space, x_new, p.nodes.X[cand], p.nodes.entry[cand], p._about)
    elif kernels.ENABLED:    # each node's LQR, from its entry's (the same matrix as the node's S)
        est = np.empty(cand.size)
        kernels.metric_from(x_new, p.nodes.X, p.space.lqr_cache.closed_loops.S, p.nodes.entry, cand, est)
        est += c_new
    else:
        est = c_new + LQRSpace.cost_to_go_each(x_new, p.nodes.X[cand], p.nodes.S[cand])
    gain = p.nodes.cost[cand] - est
    cand = cand[gain > 0]
    if cand.size == 0:
        return 0
    cand = cand[np.argsort(-gain[gain > 0])[: p.max_candidates]]
    m = cand.size
    sp = p.space
    if sp.steer_model != "nonlinear":   # each node's LQR entry is stored in the tree
        out = sp.steer_entries(np.repeat(x_new[None], m, 0), p.nodes.X[cand], p.nodes.entry[cand],
                           sp.connect_budget, p._about)
    else:
        locs = [sp.local(x) for x in p.nodes.X[cand]]
        out = sp.steer_many(np.repeat(x_new[None], m, 0), p.nodes.X[cand], locs, sp.connect_budget)
    new_cost = c_new + out.cost
    better = out.feasible() & (new_cost < p.nodes.cost[cand])
    if not better.any():
        return 0
    rows = np.flatnonzero(better)
    free = p.collision_free(out.trajectories(rows), p.nodes.time(i_new), np.asarray(out.steps)[rows])
    rows = rows[free]   # only these rows are materialised
    count = 0
    for k in rows:
        j = int(cand[k])
        if new_cost[k] >= p.nodes.cost[j]:
            continue
        if p._timed is not None and not p._timed.rewire_free(p.nodes, j, p.nodes.step[i_new] + out.steps[k]):
            continue   # the subtree would arrive when a moving keep-out is there: refused
        xs, us = out.trajectory(k)
        p.nodes.reparent(j, i_new, (xs.copy(), us.copy()), new_cost[k])
        count += 1
    p.rewires += count
    return count


def _cost_to_new(p, cand: np.ndarray, x_new, local) -> np.ndarray:
    """(m,) V_new(node) of the candidate parents (the LQR about x_new; fixed_time: its own metric)."""
    if kernels.ENABLED and p.space.steer_model != "fixed_time":
        out = np.empty(cand.size)
        kernels.metric_rows_to(p.nodes.X, cand, local.x, local.S, local.s, float(local.c), out)
        return out
    return p.space.cost_to_go(p.nodes.X[cand], x_new, local, p._about)


def _off_branch(tree, i: int, cand: np.ndarray) -> np.ndarray:
    """(m,) True where a candidate is not node i or one of its ancestors (re-parenting one to i
    would close a cycle): one walk up i's branch."""
    if kernels.ENABLED:
        out = np.empty(cand.size, bool)
        kernels.not_on_branch(tree.parent, i, cand, out)
        return out
    chain = set(tree.path(i))
    return np.fromiter((int(c) not in chain for c in cand), bool, cand.size)
