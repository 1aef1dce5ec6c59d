"""Shortcutting: OMPL's PathSimplifier and the LQR-steer variant, checked against a brute-force
dense keep-out test (plain loop over the ellipsoid inequality, far finer than the checkers' step)."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.control.setpoint import SetpointTracker
from ompl_lqr.planning.smoothing import (PolylineCheck, lqr_shortcut, ompl_shortcut, path_length, to_ompl_path,
                                         from_ompl_path, tracker_steer)
from ompl_lqr.scene.clearance import densify_polyline
from ompl_lqr.scene.ellipsoid import EllipsoidSet

CENTERS = np.array([[1.0, 0.0, 0.0], [2.2, 0.6, 0.0]])
AXES = np.array([[0.35, 0.5, 0.3], [0.3, 0.3, 0.5]])


@pytest.fixture(scope="module")
def keepouts():
    return EllipsoidSet.from_semi_axes(CENTERS, AXES)


def brute_force_free(positions: np.ndarray, step: float = 2e-3) -> bool:
    """Plain reference: walk every segment at 2 mm and test (x-c)' diag(1/a^2) (x-c) >= 1 in a loop."""
    for p, q in zip(positions[:-1], positions[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / step)))
        for s in np.linspace(0.0, 1.0, n + 1):
            x = p + s * (q - p)
            for c, a in zip(CENTERS, AXES):
                if sum(((x[i] - c[i]) / a[i]) ** 2 for i in range(3)) < 1.0:
                    return False
    return True


def jagged_path(rng, n=30):
    """From (0,0,0) over the obstacles' side to (3,0,0), a noisy zig-zag that stays free."""
    base = np.array([[0, 0, 0], [0.5, 0.9, 0.2], [1.0, 0.9, -0.2], [1.6, 0.0, 0.6], [2.2, 0.0, 0.75],
                     [2.7, 0.2, 0.2], [3.0, 0.0, 0.0]], float)
    P = densify_polyline(base, 0.12)
    P[1:-1] += rng.normal(0, 0.04, P[1:-1].shape)
    return P


def make_si(keepouts, dim=3):
    from ompl import base as ob

    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    bounds.setLow(-2.0)
    bounds.setHigh(4.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: bool(keepouts.is_free(np.array([s[0], s[1], s[2]]))))
    si.setStateValidityCheckingResolution(0.002)
    si.setup()
    return si


def test_fixture_path_is_free(keepouts, rng):
    P = jagged_path(rng)
    assert brute_force_free(P)
    assert PolylineCheck.from_keepouts(keepouts)(P)


def test_polyline_check_catches_a_segment_through_a_keepout(keepouts):
    # both ends are free, the straight segment between them crosses obstacle 0
    P = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, -0.6]])
    assert keepouts.is_free(P).all()
    assert not brute_force_free(P)
    assert not PolylineCheck.from_keepouts(keepouts)(P)


def test_ompl_path_round_trip(keepouts, rng):
    si = make_si(keepouts)
    P = jagged_path(rng)
    np.testing.assert_allclose(from_ompl_path(to_ompl_path(si, P), 3), P)


@pytest.mark.parametrize("method", ["partial", "rope", "reduce", "max"])
def test_ompl_shortcut_is_free_and_shorter(keepouts, rng, method):
    si = make_si(keepouts)
    P = jagged_path(rng)
    res = ompl_shortcut(si, P, method=method, check=PolylineCheck.from_keepouts(keepouts))
    assert res.valid
    assert brute_force_free(res.path)
    assert res.length_after < 0.9 * res.length_before
    assert res.length_after == pytest.approx(path_length(res.path))
    np.testing.assert_allclose(res.path[0], P[0])
    np.testing.assert_allclose(res.path[-1], P[-1])


def test_ompl_shortcut_rejects_unknown_method(keepouts, rng):
    with pytest.raises(InputError, match="method"):
        ompl_shortcut(make_si(keepouts), jagged_path(rng), method="bspline")


def di_setup(keepouts):
    di = double_integrator(3)
    tracker = SetpointTracker(di, h=0.05, Q=np.diag([20.0] * 3 + [1.0] * 3), R=np.eye(3))
    check = PolylineCheck.from_keepouts(keepouts)
    steer = tracker_steer(tracker, tol=0.01, max_steps=400, channels=(0, 1, 2))
    return di, tracker, check, steer


def with_velocity(P):
    return np.hstack([P, np.zeros_like(P)])


def test_lqr_shortcut_reduces_length_and_stays_free(keepouts, rng):
    _, _, check, steer = di_setup(keepouts)
    P = with_velocity(jagged_path(rng))
    res = lqr_shortcut(P, steer, check, rng=np.random.default_rng(3), iterations=60, channels=(0, 1, 2))
    assert res.accepted > 0 and res.valid
    assert res.length_after < 0.9 * res.length_before
    assert brute_force_free(res.path[:, :3])
    np.testing.assert_allclose(res.path[0], P[0])
    np.testing.assert_allclose(res.path[-1], P[-1])


def test_lqr_shortcut_segments_are_closed_loop_rollouts(keepouts, rng):
    """Feasibility: every spliced segment is the LQR closed loop of the model from its first state
    (re-simulated here step by step), ends within the steer tolerance of its target, and is free;
    the final path holds only original states and spliced ones."""
    _, tracker, check, steer = di_setup(keepouts)
    P = with_velocity(jagged_path(rng))
    res = lqr_shortcut(P, steer, check, rng=np.random.default_rng(3), iterations=60, channels=(0, 1, 2),
                       spacing=0.0)  # keep every rollout state
    assert len(res.shortcuts) == res.accepted > 0
    for seg in res.shortcuts:
        target = seg[-1].copy()
        target[3:] = 0.0
        for k in range(len(seg) - 2):
            u = tracker.control(seg[k], target)
            np.testing.assert_allclose(tracker.model.step(seg[k], u), seg[k + 1], atol=1e-12)
        assert np.max(np.abs(seg[-2, :3] - target[:3])) <= 0.01 + 1e-12
        assert brute_force_free(seg[:, :3])
    known = np.vstack([P] + res.shortcuts)
    for row in res.path:
        assert np.min(np.abs(known - row).max(axis=1)) == 0.0


def test_lqr_shortcut_never_accepts_through_a_keepout(keepouts):
    """A path whose only shortcut would cross obstacle 0: the LQR steer x_a -> x_b goes straight
    through it, so nothing may be accepted there."""
    _, _, check, steer = di_setup(keepouts)
    around = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.0, 0.7], [1.5, 0.0, 0.7], [1.5, 0.0, 0.0],
                       [1.9, 0.0, 0.0]])
    P = with_velocity(densify_polyline(around, 0.1))
    assert brute_force_free(P[:, :3])
    res = lqr_shortcut(P, steer, check, rng=np.random.default_rng(0), iterations=80, channels=(0, 1, 2))
    assert brute_force_free(res.path[:, :3])


def test_lqr_shortcut_is_reproducible(keepouts, rng):
    _, _, check, steer = di_setup(keepouts)
    P = with_velocity(jagged_path(rng))
    a = lqr_shortcut(P, steer, check, rng=np.random.default_rng(5), iterations=20, channels=(0, 1, 2))
    b = lqr_shortcut(P, steer, check, rng=np.random.default_rng(5), iterations=20, channels=(0, 1, 2))
    np.testing.assert_array_equal(a.path, b.path)


def test_lqr_shortcut_needs_a_generator(keepouts, rng):
    _, _, check, steer = di_setup(keepouts)
    with pytest.raises(InputError, match="rng"):
        lqr_shortcut(with_velocity(jagged_path(rng)), steer, check, rng=3)


def test_random_shortcut_is_free_shorter_and_reproducible(keepouts):
    from ompl_lqr.planning.smoothing import random_shortcut
    P = jagged_path(np.random.default_rng(5))
    assert brute_force_free(P)
    check = PolylineCheck.from_keepouts(keepouts)
    a = random_shortcut(P, check, rng=np.random.default_rng(1), iterations=200)
    b = random_shortcut(P, check, rng=np.random.default_rng(1), iterations=200)
    np.testing.assert_array_equal(a.path, b.path)              # same seed, same path (OMPL's is not)
    assert a.valid and brute_force_free(a.path)
    assert a.length_after < 0.9 * a.length_before
    np.testing.assert_array_equal(a.path[0], P[0])
    np.testing.assert_array_equal(a.path[-1], P[-1])
    with pytest.raises(InputError, match="rng"):
        random_shortcut(P, check, rng=3)
