"""LQR-RRT*'s tree storage (planning/tree.py): growth, rewiring bookkeeping, paths."""
import numpy as np

from ompl_lqr.planning.local_lqr import LocalLQR
from ompl_lqr.planning.tree import Tree


def _local(d=2, m=1):
    return LocalLQR(np.zeros(d), np.eye(d), np.zeros(d), 0.0, np.ones((m, d)), 0)


def _random_tree(rng, n, capacity=4):
    """n nodes, each hanging from a random earlier node; edge i is the straight pair (parent, i)."""
    t = Tree(2, 1, capacity)
    X = rng.normal(size=(n, 2))
    t.add(X[0], -1, 0.0, _local(), (X[0][None], np.zeros((0, 1))))
    for i in range(1, n):
        p = int(rng.integers(i))
        t.add(X[i], p, t.cost[p] + rng.uniform(0.1, 1.0), _local(), (np.stack([X[p], X[i]]), np.zeros((1, 1))))
    return t, X


def test_growth_keeps_every_row(rng):
    t, X = _random_tree(rng, 40, capacity=4)        # grown by doubling 4 -> 64
    assert t.n == 40 and t.capacity == 64
    np.testing.assert_array_equal(t.X[:40], X)
    for i in range(1, 40):
        assert i in t.children[t.parent[i]]
    arrays = t.arrays()
    assert arrays["states"].shape == (40, 2) and arrays["parent"][0] == -1


def test_reparent_moves_the_subtree_and_keeps_its_edge_costs(rng):
    t, X = _random_tree(rng, 60)
    edge = {i: t.cost[i] - t.cost[t.parent[i]] for i in range(1, 60)}
    j = max(range(1, 60), key=lambda i: len(t.children[i]))        # a node with a subtree
    below = set()
    stack = list(t.children[j])
    while stack:
        k = stack.pop()
        below.add(k)
        stack.extend(t.children[k])
    new_parent = next(i for i in range(60) if i != j and i not in below and i != t.parent[j])
    before = t.cost[:60].copy()
    t.reparent(j, new_parent, (np.stack([X[new_parent], X[j]]), np.zeros((1, 1))), t.cost[new_parent] + 0.05)
    assert t.parent[j] == new_parent and j in t.children[new_parent]
    assert t.cost[j] == t.cost[new_parent] + 0.05
    for i in range(1, 60):                       # a plain recomputation along the parent chain
        if i in below:
            assert abs((t.cost[i] - t.cost[t.parent[i]]) - edge[i]) < 1e-12
        elif i != j:
            assert t.cost[i] == before[i]
    assert sum(len(c) for c in t.children) == 59
    np.testing.assert_array_equal(t.edge_target[j], X[j])


def test_arrival_steps_follow_the_edges_and_move_with_a_rewire(rng):
    """Each node arrives len(edge controls) steps after its parent; a rewire shifts the moved
    subtree's arrival by the change of the moved node's own arrival (plain recursion as reference)."""
    t = Tree(2, 1, capacity=4, dt=0.2, t0=3.0)
    t.add(np.zeros(2), -1, 0.0, _local(), (np.zeros((1, 2)), np.zeros((0, 1))))
    for i in range(1, 40):
        p, k = int(rng.integers(i)), int(rng.integers(1, 6))
        t.add(rng.normal(size=2), p, t.cost[p] + 1.0, _local(), (np.zeros((k + 1, 2)), np.zeros((k, 1))))
    def arrival(i):
        return 0 if i == 0 else arrival(int(t.parent[i])) + len(t.edges[i][1])
    assert [t.step[i] for i in range(40)] == [arrival(i) for i in range(40)]
    assert t.time(0) == 3.0 and t.time(5) == 3.0 + 0.2 * t.step[5]
    j = max(range(1, 40), key=lambda i: len(t.children[i]))     # a node with a subtree
    t.reparent(j, 0, (np.zeros((8, 2)), np.zeros((7, 1))), 0.5)
    assert [t.step[i] for i in range(40)] == [arrival(i) for i in range(40)]
    np.testing.assert_allclose(t.arrays()["time"], 3.0 + 0.2 * t.step[:40])


def test_dense_path_joins_the_edges_root_to_node(rng):
    t, X = _random_tree(rng, 30)
    i = 29
    chain = t.path(i)
    assert chain[0] == 0 and chain[-1] == i
    assert all(t.parent[b] == a for a, b in zip(chain, chain[1:]))
    xs, us = t.dense_path(i)
    np.testing.assert_array_equal(xs, X[chain])
    assert us.shape == (len(chain) - 1, 1)


def test_goal_set_queries(rng):
    t, _ = _random_tree(rng, 10)
    assert t.best_goal_node() == -1 and t.best_goal_cost() == float("inf")
    t.at_goal[[3, 7]] = True
    best = 3 if t.cost[3] <= t.cost[7] else 7
    assert t.best_goal_node() == best and t.best_goal_cost() == t.cost[best]
