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
    s, c = rng.normal(size=d), 0.7                # the general form of the metric (s, c) and its row variants
    dx = X[:n] - x
    full = 0.5 * np.einsum("ni,ni->n", dx @ S, dx) + dx @ s + c
    out = np.empty(n)
    kernels.metric_to(X[:n], x, S, s, c, out)
    np.testing.assert_allclose(out, full, rtol=1e-12, atol=1e-12 * np.abs(full).max())
    rows = np.array([3, 0, 499, 3])
    out = np.empty(4)
    kernels.metric_rows_to(X, rows, x, S, s, c, out)
    np.testing.assert_allclose(out, full[rows], rtol=1e-12)
    Sj = np.stack([S, 2 * S, S + np.eye(d), S])
    kernels.metric_from(x, X, Sj[::-1], np.array([3, 2, 1, 0] + [9] * 696), np.arange(4), out)
    np.testing.assert_allclose(out, [0.5 * (x - X[j]) @ Sj[j] @ (x - X[j]) for j in range(4)], rtol=1e-12)


def test_steer_batch_on_a_scalar_loop_reaches_costs_and_tests_the_inputs_taken():
    # dx_k = 0.5^k, V_k = 0.25^k: reached at k = 4 (0.25^4 <= 0.01), inputs u_k = -2 (0.5^k)
    loops = [np.array([[[0.5]]]), np.ones((1, 1, 1)), np.ones((1, 1, 1)), np.array([[[-2.0]]]),
             np.zeros((1, 1)), np.zeros((1, 1, 1))]
    D, T = np.array([[1.0], [np.nan], [1.0]]), np.zeros((3, 1))
    steps, reached, cost = np.empty(3, np.int64), np.empty(3, bool), np.empty(3)
    G, within = np.empty((3, 1)), np.empty(3, bool)
    ids = np.zeros(3, np.int64)
    kernels.steer_batch(*loops, ids, D, T, 0.01, 10, np.array([-3.0]), np.array([3.0]), steps, reached, cost, G, within)
    assert steps.tolist() == [4, 10, 4] and reached.tolist() == [True, False, True]
    assert within.tolist() == [True, False, True]          # NaN inputs are outside the limits
    assert cost[0] == pytest.approx(0.5 * sum(0.25 ** k for k in range(4)), rel=1e-15)
    kernels.steer_batch(*loops, ids, D, T, 0.01, 10, np.array([-1.5]), np.array([3.0]), steps, reached, cost, G, within)
    assert within.tolist() == [False, False, False]        # u_0 = -2 < -1.5
    kernels.steer_batch(*loops, ids, D, T, 0.2, 10, np.array([-0.3]), np.array([3.0]), steps, reached, cost, G, within)
    assert steps[0] == 2 and not within[0]                 # u_1 = -1 < -0.3 within the 2 steps taken
    kernels.steer_batch(*loops, ids, D, T, 0.2, 10, np.array([-1.1]), np.array([3.0]), steps, reached, cost, G, within)
    assert steps[0] == 2 and not within[0]                 # u_0 = -2
    loops[0] = np.array([[[0.5]]])
    kernels.steer_batch(*loops, ids, D, T, 0.0624, 10, np.array([-1.1]), np.array([3.0]), steps, reached, cost, G, within)
    assert steps[0] == 3


@needs_numba
@pytest.mark.parametrize("scene", ["printer_to_site", "cluttered", "narrow_passage"])
def test_first_collision_compiled_equals_the_numpy_check(numpy_path, scene, rng):
    checker = PlanningProblem.from_scene(Scene.load(scene)).checker
    assert checker._point_test is not None
    low, high = checker.low, checker.high
    lo, hi = np.where(np.isfinite(low), low, -3.0), np.where(np.isfinite(high), high, 3.0)
    # random walks (steps up to ~3 x the resolution, so segments get interior tests), some leaving the box
    starts = rng.uniform(lo - 0.2, hi + 0.2, size=(300, 1, 3))
    walks = starts + np.cumsum(rng.normal(scale=checker.resolution, size=(300, 16, 3)), axis=1)
    X = np.concatenate([walks, np.zeros((300, 16, 9))], axis=2)
    X[:, :, checker.position_indices] = walks
    X[7, 3, 0] = np.nan
    numpy_path(False)
    want = checker.first_collision(X)
    numpy_path(True)
    got = checker.first_collision(X)
    np.testing.assert_array_equal(got, want)
    assert (want == -1).any() and (want == 15).any() and ((want >= 0) & (want < 15)).any()
    assert checker.first_collision(X[5]) == want[5] and checker.trajectories_free(X[:9]).tolist() == (want[:9] == 15).tolist()


def _tree(configuration: str, iterations: int, seed: int = 0) -> dict:
    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"))
    planner = problem.make_planner(configuration, seed=seed)
    problem.ss.setPlanner(planner)
    problem.ss.solve(0.0)             # the set-up (root, goal, sampling box) without iterations
    for _ in range(iterations):
        planner.iterate()
    return {**planner.tree(), "rewires": planner.rewires}


@needs_numba
@pytest.mark.parametrize("configuration", ["lqr_rrtstar", "lqr_rrtstar_guided", "lqr_rrtstar_kinodynamic"])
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
