"""The fast linear steer (planning/linear_steer.py: quadratic forms, lazy states) against the
materialised computation it replaced (tests/_linear_steer_reference.py), row by row."""
import numpy as np
import pytest

from _linear_steer_reference import steer_linear_dense
from _planning_world import space as di_space
from ompl_lqr.errors import InputError
from ompl_lqr.planning import kernels, linear_steer
from ompl_lqr.planning.space import LQRSpace


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def steer_path(request, monkeypatch):
    """Every test on both evaluations of the forms: the compiled kernels and the numpy path."""
    if request.param == "compiled" and kernels.njit is None:
        pytest.skip("numba is not installed: only the numpy path exists")
    monkeypatch.setattr(kernels, "ENABLED", request.param == "compiled")
    return request.param


@pytest.fixture(scope="module")
def base_space(astrobee):
    lo = np.r_[-2 * np.ones(3), -0.6 * np.ones(3), -0.2 * np.ones(6)]
    return LQRSpace(astrobee, planned="base", bounds=(lo, -lo), dt=0.2, steer_steps=15, connect_steps=60)


def _batch(sp, rng, m, moving, spread=0.6):
    X0 = sp.sample_uniform(rng, m) * spread
    T = sp.sample_uniform(rng, m) * spread
    if not moving:
        T[:, sp.rate_indices] = 0.0
    return X0, T


def _assert_same(sp, fast, dense):
    np.testing.assert_array_equal(fast.reached, dense.reached)
    np.testing.assert_array_equal(fast.steps, dense.steps)
    np.testing.assert_array_equal(fast.within_limits, dense.within_limits)
    np.testing.assert_array_equal(fast.feasible(), dense.feasible())
    np.testing.assert_allclose(fast.cost, dense.cost, rtol=1e-12, atol=1e-12)
    for i in range(len(fast.steps)):
        xs, us = fast.trajectory(i)
        rx, ru = dense.trajectory(i)
        np.testing.assert_allclose(xs, rx, rtol=0, atol=1e-12)
        np.testing.assert_allclose(us, ru, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.states, dense.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.controls, dense.controls, rtol=0, atol=1e-12)


@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("N", [15, 60])
def test_one_entry_batches_equal_the_dense_steer(base_space, rng, moving, N):
    sp = base_space
    X0, T = _batch(sp, rng, 12, moving)
    T[:] = T[0]                                  # one target (choose-parent), one entry
    loc = sp.local(T[0])
    _assert_same(sp, linear_steer.steer_linear(sp, X0, T, loc.entry, N), steer_linear_dense(sp, X0, T, loc.entry, N))


@pytest.mark.parametrize("moving", [False, True])
def test_mixed_entry_batches_equal_the_dense_steer(base_space, rng, moving):
    sp = base_space
    X0, T = _batch(sp, rng, 10, moving)
    X0[:] = X0[0]                                # one start, many targets (rewire)
    ids = np.array([sp.local(t).entry for t in T])
    assert len(set(ids.tolist())) > 2
    _assert_same(sp, linear_steer.steer_linear(sp, X0, T, ids, 60), steer_linear_dense(sp, X0, T, ids, 60))


def test_reached_and_limited_cases_are_both_covered(base_space, rng):
    """The batches above must exercise every branch: reached and not, inside and outside the limits."""
    sp = base_space
    X0, T = _batch(sp, rng, 40, False, spread=1.0)
    X0[: 20, sp.rate_indices] = 0.0
    T[20:] = X0[20:] + 0.02 * (T[20:] - X0[20:])  # short steers reach
    ids = np.array([sp.local(t).entry for t in T])
    fast, dense = linear_steer.steer_linear(sp, X0, T, ids, 60), steer_linear_dense(sp, X0, T, ids, 60)
    _assert_same(sp, fast, dense)
    assert fast.reached.any() and (~fast.reached).any()
    assert fast.within_limits.any() and (~fast.within_limits).any()


def test_feasible_only_tests_the_limits_of_reached_rows(base_space, rng):
    sp = base_space
    X0, T = _batch(sp, rng, 8, False)
    loc = sp.local(T[0])
    T[:] = T[0]
    a = linear_steer.steer_linear(sp, X0, T, loc.entry, 60)
    feasible = a.feasible()                         # before within_limits is ever asked for
    b = linear_steer.steer_linear(sp, X0, T, loc.entry, 60)
    np.testing.assert_array_equal(feasible, b.reached & b.within_limits)


def test_affine_system_and_horizon_check():
    sp = di_space(steer_steps=20, connect_steps=80)
    X0 = np.array([[0.0, 0, 0, 0], [0.5, -0.2, 0.1, 0.0]])
    T = np.array([[1.0, 0.5, 0, 0], [1.0, 0.5, 0.2, 0.0]])  # a rest target and a moving one
    e = sp.local(T[0]).entry
    _assert_same(sp, linear_steer.steer_linear(sp, X0, T, e, 80), steer_linear_dense(sp, X0, T, e, 80))
    with pytest.raises(InputError, match="max_steps"):
        linear_steer.steer_linear(sp, X0, T, e, 81)


def test_a_reached_rest_target_costs_at_least_one_minus_tol_times_the_metric(base_space, rng):
    """The bound connect_to_goal prunes with: V_k = V_0 - cost_k on the LQR closed loop (Lyapunov)."""
    sp = base_space
    X0, T = _batch(sp, rng, 30, False)
    X0[:, sp.rate_indices] *= 0.1
    reached = 0
    for x0, t in zip(X0, T):
        loc = sp.local(t)
        out = linear_steer.steer_linear(sp, x0[None], t[None], loc.entry, 60)
        V0 = float(sp.cost_to_go(x0[None], t, loc)[0])
        if out.reached[0]:
            reached += 1
            assert out.cost[0] >= (1.0 - sp.reach_tolerance - 1e-6) * V0
        assert out.cost[0] <= V0 * (1 + 1e-9)
    assert reached >= 10
