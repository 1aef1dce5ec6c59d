"""The compiled kernels (planning/kernels.py) against the numpy expressions they replace, and whole
LQR-RRT* trees grown with the kernels against the same trees grown by the numpy path (the
reference: ``kernels.ENABLED = False``): the same nodes, parents and costs."""
import numpy as np
import pytest

from ompl_lqr.planning import kernels
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene

needs_numba = pytest.mark.skipif(kernels.njit is None, reason="numba is not installed: the numpy path runs")


@pytest.fixture
def numpy_path(monkeypatch):
    """Switch the kernels off for one test (the reference path)."""
    def use(enabled: bool) -> None:
        monkeypatch.setattr(kernels, "ENABLED", enabled)
    return use


def test_metric_rows_equals_the_numpy_expansion(rng):
    n, d = 500, 12
    X = rng.normal(size=(700, d))
    A = rng.normal(size=(d, d))
    S = A @ A.T + d * np.eye(d)
    x = rng.normal(size=d)
    q = np.empty(700)
    q[:100] = np.einsum("ni,ni->n", X[:100] @ S, X[:100])       # rows filled earlier
    V = np.empty(n)
    kernels.metric_rows(X, S, q, 100, n, x, V)
    ref_q = np.einsum("ni,ni->n", X[:n] @ S, X[:n])
    b = S @ x
    ref = 0.5 * ref_q - X[:n] @ b + 0.5 * (x @ b)
    np.testing.assert_allclose(q[:n], ref_q, rtol=1e-12)
    np.testing.assert_allclose(V, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(V, 0.5 * np.einsum("ni,ij,nj->n", X[:n] - x, S, X[:n] - x), rtol=1e-9)


def test_smallest_is_the_k_smallest_in_order_ties_to_the_earlier(rng):
    V = rng.random(1000)
    for k in (1, 7, 28, 999):
        idx = kernels.smallest(V, k)
        assert sorted(idx.tolist()) == sorted(np.argpartition(V, k - 1)[:k].tolist())
        assert np.all(np.diff(V[idx]) >= 0)
    W = np.array([3.0, 1.0, 2.0, 1.0, 1.0, 0.5])
    assert kernels.smallest(W, 3).tolist() == [5, 1, 3]


def test_inputs_within_rejects_nan_and_checks_only_the_steps_taken():
    U = np.zeros((4, 1, 2))
    U0 = np.ones((4, 1, 1))
    U0[3] = 100.0                       # only step 3 leaves the limits
    D = np.array([[0.5], [np.nan]])
    G = np.zeros((2, 1))
    out = np.empty(2, bool)
    lo, hi = np.array([-1.0]), np.array([1.0])
    kernels.inputs_within(U, U0, D, G, np.array([3, 1]), np.array([0, 1]), lo, hi, out)
    assert out.tolist() == [True, False]
    kernels.inputs_within(U, U0, D, G, np.array([4, 0]), np.array([0, 1]), lo, hi, out)
    assert out.tolist() == [False, True]


def _tree(configuration: str, iterations: int, seed: int = 0) -> dict:
    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"))
    planner = problem.make_planner(configuration, seed=seed)
    problem.ss.setPlanner(planner)
    problem.ss.solve(0.0)             # the set-up (root, goal, sampling box) without iterations
    for _ in range(iterations):
        planner.iterate()
    return {**planner.tree(), "rewires": planner.rewires}


@needs_numba
@pytest.mark.parametrize("configuration", ["lqr_rrtstar", "lqr_rrtstar_guided"])
def test_trees_grown_with_the_kernels_equal_the_numpy_trees(numpy_path, configuration):
    numpy_path(False)
    ref = _tree(configuration, 500)
    numpy_path(True)
    got = _tree(configuration, 500)
    assert len(ref["parent"]) > 300 and ref["rewires"] > 0
    np.testing.assert_array_equal(got["parent"], ref["parent"])
    np.testing.assert_array_equal(got["at_goal"], ref["at_goal"])
    assert got["rewires"] == ref["rewires"]
    np.testing.assert_allclose(got["states"], ref["states"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["cost"], ref["cost"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["time"], ref["time"], rtol=0, atol=1e-12)
