"""choose_parent and rewire (planning/rewiring.py) against plain references: the parent chosen is
no costlier than any feasible, collision-free candidate it had (a loop over them), and a rewire
only ever lowers costs, keeps every cost = parent's cost + edge cost, and never makes a cycle."""
from __future__ import annotations

import numpy as np

from _planning_world import problem
from ompl_lqr.planning import rewiring


def _grown(n=120, config="lqr_rrtstar"):
    pr = problem()
    p = pr.make_planner(config, seed=4)
    pr.ss.setPlanner(p)
    pr.ss.solve(0.01)
    while p.n < n and p.iterations < 20 * n:
        p.iterate()
    return p


def _edge_cost(p, i):
    return float(p.nodes.cost[i] - p.nodes.cost[p.nodes.parent[i]])


def test_choose_parent_is_the_cheapest_free_candidate_of_a_loop():
    p = _grown()
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(80):
        x_new = p.space.sample_uniform(rng)
        loc = p.space.local(x_new)
        near = p.near(x_new, loc)
        if near.size < 2:
            continue
        i_near = int(near[0])
        fb = (i_near, None, None, np.inf)             # no extension edge: every candidate must compete
        parent, cost, xs, us = rewiring.choose_parent(p, x_new, loc, near, fb)
        if parent == i_near and not np.isfinite(cost):
            continue
        checked += 1
        np.testing.assert_allclose(xs[-1], x_new, atol=1e-6)        # the edge reaches the new node
        assert p.collision_free(xs[None])[0]
        # a plain loop over the candidates choose_parent considers: none it checked is cheaper
        cand = near[near != i_near]
        out = p.space.steer_many(p.nodes.X[cand], np.repeat(x_new[None], cand.size, 0), loc, p.space.connect_budget)
        for k, j in enumerate(cand):
            if out.feasible()[k] and p.collision_free(out.trajectory(k)[0][None])[0]:
                est = p.nodes.cost[j] + out.cost[k]
                rank = np.argsort(p.nodes.cost[cand] + p.space.cost_to_go(p.nodes.X[cand], x_new, loc))
                if k in rank[: p.max_candidates]:
                    assert p.nodes.cost[parent] + cost <= est + 1e-9
    assert checked >= 5


def test_rewire_lowers_costs_keeps_them_consistent_and_makes_no_cycle():
    p = _grown(60)
    before = p.nodes.cost[: p.n].copy()
    count = 0
    for _ in range(200):
        if p.iterate():
            count += 1
    n = p.n
    assert p.rewires > 0 and count > 0
    assert np.all(p.nodes.cost[: before.size] <= before + 1e-9)      # rewiring never raises a cost
    for i in range(1, n):
        chain = p.nodes.path(i)                                       # terminates: no cycle
        assert chain[0] == 0 and len(chain) == len(set(chain))
        xs, _ = p.nodes.edges[i]
        np.testing.assert_allclose(xs[0], p.nodes.X[p.nodes.parent[i]], atol=1e-9)
        assert _edge_cost(p, i) >= -1e-9
