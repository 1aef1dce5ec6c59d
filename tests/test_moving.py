"""Moving keep-outs in time (ompl_lqr/scene/moving.py): the closed-form checks of a point moving
along a segment or holding still, against dense-time brute force, and the static/moving split."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.scene import EllipsoidSet, KeepOuts, MeshKeepOuts, MeshObstacle, Motion
from ompl_lqr.scene.moving import breakpoints, hold_values, moving_segment_values, split_moving


def _moving_set():
    """Two ellipsoids moving on different schedules (waypoints with a standstill, a constant velocity)."""
    sweep = Motion(np.array([0.0, 2.0, 3.5, 6.0]), np.array([[0, 0, 0], [1.5, 0, 0], [1.5, 1.0, 0], [0, 1.0, 0.5]]))
    return EllipsoidSet.from_semi_axes([[1, 0, 0], [0, 1, 0]], [[0.4, 0.2, 0.3], [0.3, 0.3, 0.3]],
                                       rpy=[[0.3, 0.1, 0.5], [0, 0, 0]],
                                       motions=(sweep, Motion.constant_velocity([0.3, -0.2, 0.1])))


def test_moving_segment_values_are_the_minimum_a_dense_time_check_approaches(rng):
    """The closed form (segments split at the schedules' waypoints) against 1501 instants per
    segment: never above the sampled minimum, within its sampling error, and the same verdict."""
    ells = _moving_set()
    S = 600
    A = rng.uniform([0.0, -0.5, -0.3], [2.0, 1.5, 0.5], (S, 3))     # around the schedules' paths
    B = A + rng.normal(0, 0.3, (S, 3))
    ta = rng.uniform(-1, 7, S)
    tb = ta + rng.uniform(0, 0.6, S)
    fast = moving_segment_values(ells, A, B, ta, tb)
    s = np.linspace(0, 1, 1501)
    X = A[:, None] + s[None, :, None] * (B - A)[:, None]
    T = ta[:, None] + s[None] * (tb - ta)[:, None]
    brute = ells.min_value(X.reshape(-1, 3), T.reshape(-1)).reshape(S, -1).min(axis=1)
    assert np.all(fast <= brute + 1e-12) and np.max(brute - fast) < 5e-3
    clear = np.abs(brute) > 5e-3
    np.testing.assert_array_equal((fast >= 0)[clear], (brute >= 0)[clear])
    assert 10 < np.sum(brute < 0) < S - 10                          # both outcomes exercised
    # equal times: the point at that instant; no obstacle: +inf; times that run backwards: an error
    np.testing.assert_allclose(moving_segment_values(ells, A[:5], A[:5], ta[:5], ta[:5]),
                               [ells.min_value(A[k], ta[k]) for k in range(5)], rtol=1e-12, atol=1e-12)
    assert np.all(np.isinf(moving_segment_values(EllipsoidSet.empty(), A[:3], B[:3], ta[:3], tb[:3])))
    with pytest.raises(InputError):
        moving_segment_values(ells, A[:1], B[:1], [1.0], [0.5])


def test_hold_values_cover_every_later_time(rng):
    """A robot holding at a point from time t on, against 60 s of dense instants (the schedules end
    at 6 s; the constant-velocity keep-out keeps moving: the closed form follows it as a ray)."""
    ells = _moving_set()
    P = rng.uniform(-0.5, 2.5, (200, 3))
    t = rng.uniform(-1, 8, 200)
    fast = hold_values(ells, P, t)
    tt = t[:, None] + np.linspace(0, 60, 6001)[None]
    brute = ells.min_value(np.repeat(P, tt.shape[1], 0), tt.reshape(-1)).reshape(len(P), -1).min(axis=1)
    assert np.all(fast <= brute + 1e-12) and np.max(brute - fast) < 1e-2
    clear = np.abs(brute) > 1e-2
    np.testing.assert_array_equal((fast >= 0)[clear], (brute >= 0)[clear])
    assert np.sum(brute < 0) > 5


def test_split_moving_separates_what_needs_times():
    ells = _moving_set().union(EllipsoidSet.from_semi_axes([[5, 5, 5]], [0.2, 0.2, 0.2], names=("still",)))
    keep = KeepOuts.build(ells, MeshKeepOuts([MeshObstacle.box([0.2, 0.2, 0.2], [4, 4, 4], name="box")]))
    static, moving = split_moving(keep)
    assert static.names == ("still", "box") and moving.names == ("ellipsoid_0", "ellipsoid_1")
    assert not static.ellipsoids.has_motion and static.physical.names == ("still",)
    np.testing.assert_array_equal(moving.P, keep.ellipsoids.P[:2])
    bare_static, bare_moving = split_moving(ells)
    assert bare_static.names == ("still",) and len(bare_moving) == 2
    assert breakpoints(ells).tolist() == [0.0, 1.0, 2.0, 3.5, 6.0]
