"""EllipsoidSet: the vectorised checker against plain loops, inflation soundness, moving obstacles."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from ompl_lqr.errors import InputError, NotFiniteError, NotPositiveDefiniteError, ShapeError
from ompl_lqr.scene import EllipsoidSet, Motion, ellipsoid_matrix
from ompl_lqr.model.rotations import rotation


def random_set(rng, m=7, motions=()):
    centers = rng.uniform(-2, 2, (m, 3))
    semi = rng.uniform(0.05, 1.0, (m, 3))
    rpy = rng.uniform(-np.pi, np.pi, (m, 3))
    return EllipsoidSet.from_semi_axes(centers, semi, rpy, motions=motions)


def reference_center(motion, center, t):
    if motion is None:
        return center
    times, off = motion.times, motion.offsets
    if motion.extrapolate and (t < times[0] or t > times[-1]):
        k = 0 if t < times[0] else len(times) - 2
        slope = (off[k + 1] - off[k]) / (times[k + 1] - times[k])
        return center + off[k] + slope * (t - times[k])
    return center + np.array([np.interp(t, times, off[:, j]) for j in range(3)])


def reference_values(eset, points, times):
    """The paper's 'simple for-loop': one point, one obstacle at a time."""
    out = np.empty((len(points), len(eset)))
    for n, (x, t) in enumerate(zip(points, times)):
        for i in range(len(eset)):
            d = x - reference_center(eset.motions[i], eset.centers[i], t)
            out[n, i] = float(d @ eset.P[i] @ d) - 1.0
    return out


def test_values_match_double_loop(rng):
    eset = random_set(rng)
    pts = rng.uniform(-3, 3, (400, 3))
    ref = reference_values(eset, pts, np.zeros(len(pts)))
    np.testing.assert_allclose(eset.values(pts), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(eset.is_free(pts), (ref >= 0).all(axis=1))
    np.testing.assert_allclose(eset.min_value(pts), ref.min(axis=1), rtol=1e-12, atol=1e-12)
    assert 0 < (~eset.is_free(pts)).sum() < len(pts)  # both outcomes are exercised


def test_moving_values_match_double_loop(rng):
    motions = (Motion([0.0, 2.0, 5.0], [[0, 0, 0], [1, 0, 0], [1, 2, -1]]), None,
               Motion.constant_velocity([0.2, -0.1, 0.3]), Motion([1.0, 3.0], [[0, 0, 0], [0, 0, 1]], extrapolate=True))
    eset = random_set(rng, m=4, motions=motions)
    pts = rng.uniform(-3, 3, (300, 3))
    times = rng.uniform(-1.0, 7.0, len(pts))  # before, during and after the schedules
    np.testing.assert_allclose(eset.values(pts, times), reference_values(eset, pts, times), rtol=1e-12, atol=1e-12)


def test_single_point_and_empty_set():
    eset = EllipsoidSet.from_semi_axes([[0, 0, 0]], [1, 1, 1])
    assert eset.is_free([2, 0, 0]) is True and eset.is_free([0.5, 0, 0]) is False
    assert eset.is_free([1, 0, 0])  # on the boundary counts as free, as in Eq. (ellcon)
    empty = EllipsoidSet.empty()
    assert empty.is_free(np.zeros((3, 3))).all() and np.isinf(empty.clearance([0, 0, 0]))
    assert np.isinf(empty.smallest_semi_axis())


def test_semi_axes_and_matrix():
    P = ellipsoid_matrix([0.3, 0.1, 0.2], [0.4, -0.2, 1.0])
    eset = EllipsoidSet(np.zeros((1, 3)), P[None])
    np.testing.assert_allclose(eset.semi_axes, [[0.1, 0.2, 0.3]])
    assert eset.smallest_semi_axis() == pytest.approx(0.1)


def grown_samples(rng, semi, rpy, Q2, n=20000):
    """Points of E + E(Q2): boundary of E plus boundary of the second ellipsoid (the extreme points)."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    R = rotation(rpy)
    x = (u * semi) @ R.T
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    L = np.linalg.cholesky(Q2 + 1e-15 * np.eye(3))
    return x + w @ L.T


@pytest.mark.parametrize("semi", [(1.0, 0.01, 0.3), (0.2, 0.2, 0.2), (0.5, 0.12, 0.09)])
def test_radius_inflation_contains_minkowski_sum(rng, semi):
    rpy = (0.3, -0.5, 1.1)
    eset = EllipsoidSet.from_semi_axes([[0, 0, 0]], semi, rpy)
    grown = eset.inflated(radius=0.25)
    y = grown_samples(rng, np.array(semi), rpy, 0.25**2 * np.eye(3))
    assert grown.values(y).max() <= 1e-9  # every point of part + robot ball is inside


def test_naive_semi_axes_plus_radius_is_not_conservative(rng):
    # the reason for the Kurzhanski bound: a + r pokes out of thin ellipsoids
    semi, r = np.array([1.0, 0.01, 0.3]), 0.25
    naive = EllipsoidSet.from_semi_axes([[0, 0, 0]], semi + r)
    assert naive.values(grown_samples(rng, semi, (0, 0, 0), r**2 * np.eye(3))).max() > 0.1


def test_sphere_inflation_is_exact():
    grown = EllipsoidSet.from_semi_axes([[0, 0, 0]], [0.2, 0.2, 0.2]).inflated(radius=0.25)
    np.testing.assert_allclose(grown.semi_axes, [[0.45, 0.45, 0.45]])


def test_inflation_only_grows(rng):
    eset = random_set(rng)
    cov = np.diag([0.01, 0.004, 0.02])
    for grown in (eset.inflated(radius=0.25), eset.inflated(covariance=cov), eset.scaled(1.3),
                  eset.inflated(radius=0.1, covariance=cov, k_sigma=2.0)):
        pts = rng.uniform(-3, 3, (2000, 3))
        after, before = grown.is_free(pts), eset.is_free(pts)
        assert np.all(before[after])  # free after inflation => free before
        assert np.count_nonzero(before & ~after) > 0  # and strictly larger


def test_covariance_inflation_contains_k_sigma_sum(rng):
    semi, rpy = np.array([0.4, 0.1, 0.2]), (0.0, 0.3, -0.7)
    cov = np.array([[0.02, 0.005, 0.0], [0.005, 0.01, 0.0], [0.0, 0.0, 0.003]])
    grown = EllipsoidSet.from_semi_axes([[0, 0, 0]], semi, rpy).inflated(covariance=cov, k_sigma=3.0)
    assert grown.values(grown_samples(rng, semi, rpy, 9.0 * cov)).max() <= 1e-9


def exact_distance(point, center, P):
    """Euclidean distance from an outside point to an ellipsoid (Lagrange multiplier root)."""
    lam_p, V = np.linalg.eigh(P)
    a2 = 1.0 / lam_p
    y = V.T @ (point - center)
    g = lambda lam: np.sum(a2 * y**2 / (a2 + lam) ** 2) - 1.0
    lam = brentq(g, 0.0, 1e3 * (1 + np.linalg.norm(y)) ** 2)
    return float(np.linalg.norm(y - a2 * y / (a2 + lam)))


def test_clearance_is_a_lower_bound_outside(rng):
    eset = random_set(rng, m=3)
    pts = rng.uniform(-4, 4, (200, 3))
    pts = pts[eset.is_free(pts)]
    exact = np.array([[exact_distance(p, eset.centers[i], eset.P[i]) for i in range(3)] for p in pts]).min(axis=1)
    bound = eset.clearance(pts)
    assert np.all(bound >= 0) and np.all(bound <= exact + 1e-9)
    inside = rng.uniform(-3, 3, (500, 3))
    inside = inside[~eset.is_free(inside)]
    assert np.all(eset.clearance(inside) < 0)


def test_moving_obstacle_at_time():
    eset = EllipsoidSet.from_semi_axes([[0, 0, 0]], [0.5, 0.5, 0.5],
                                       motions=[Motion([0.0, 10.0], [[0, 0, 0], [10, 0, 0]])])
    pts = np.array([[5.0, 0, 0]] * 3)
    np.testing.assert_array_equal(eset.is_free(pts, t=[0.0, 5.0, 20.0]), [True, False, True])
    assert not eset.is_free([10, 0, 0], t=99.0)  # stands still at its last waypoint
    assert eset.end_time() == 10.0
    with pytest.raises(InputError, match="t: some obstacles move"):
        eset.is_free(pts)
    moving = EllipsoidSet.from_semi_axes([[0, 0, 0]], [0.5, 0.5, 0.5], motions=[Motion.constant_velocity([1, 0, 0])])
    assert not moving.is_free([20, 0, 0], t=20.0) and moving.is_free([0, 0, 0], t=20.0)


def test_with_obstacle_grows_a_copy():
    eset = EllipsoidSet.from_semi_axes([[0, 0, 0]], [0.2, 0.2, 0.2], names=["a"])
    more = eset.with_obstacle([1, 0, 0], np.eye(3) / 0.04, name="b")
    assert len(eset) == 1 and more.names == ("a", "b")
    assert eset.is_free([1, 0, 0]) and not more.is_free([1, 0, 0])
    assert more.blocking([1.1, 0, 0]) == ["b"]


@pytest.mark.parametrize("kwargs, error, field", [
    (dict(centers=[[0, 0, 0]], P=[[[1, 0, 0], [0, -1, 0], [0, 0, 1]]]), NotPositiveDefiniteError, "P[0]"),
    (dict(centers=[[0, 0, 0]], P=[[[1, 2, 0], [0, 1, 0], [0, 0, 1]]]), NotPositiveDefiniteError, "P[0]"),
    (dict(centers=[[0, np.nan, 0]], P=[np.eye(3)]), NotFiniteError, "centers"),
    (dict(centers=[[0, 0]], P=[np.eye(3)]), ShapeError, "centers"),
    (dict(centers=[[0, 0, 0]], P=[np.eye(2)]), ShapeError, "P"),
    (dict(centers=[[0, 0, 0]] * 2, P=[np.eye(3)] * 2, names=("a", "a")), InputError, "names"),
])
def test_validation_names_the_field(kwargs, error, field):
    with pytest.raises(error) as info:
        EllipsoidSet(**kwargs)
    assert info.value.field == field


def test_bad_inflation_and_motion_arguments():
    eset = EllipsoidSet.from_semi_axes([[0, 0, 0]], [1, 1, 1])
    with pytest.raises(InputError, match="robot_radius"):
        eset.inflated(radius=-0.1)
    with pytest.raises(NotPositiveDefiniteError, match="covariance"):
        eset.inflated(covariance=-np.eye(3))
    with pytest.raises(InputError, match="strictly increasing"):
        Motion([0.0, 0.0], [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(InputError, match="semi_axes"):
        ellipsoid_matrix([0.1, 0.0, 0.2])
