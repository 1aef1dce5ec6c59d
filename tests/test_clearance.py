"""The one clearance module (scene/clearance.py): the densifier against a plain loop, the exact
segment test against dense sampling, the per-keep-out profiles against the shape classes, and the
one ClearanceReport (minima per body and keep-out, worst sample, resolution)."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.scene import EllipsoidSet, Inflation, KeepOuts, MeshKeepOuts, MeshObstacle, Motion
from ompl_lqr.scene.clearance import (ClearanceReport, ball_profiles, densify_polyline, point_profiles, points_free,
                                      polyline_clearance, sampling_step, segment_samples, segment_values,
                                      segments_clear, subdivide)


def loop_densify(P, step, channels=None, times=None):
    """Plain reference: walk each segment, inserting k/n of the way for k = 1..n-1."""
    rows, ts = [P[0]], [] if times is None else [times[0]]
    for i in range(len(P) - 1):
        a, b = P[i], P[i + 1]
        sub = (b - a) if channels is None else (b - a)[list(channels)]
        n = max(1, int(np.ceil(np.sqrt(sum(v * v for v in sub)) / step)))
        for k in range(1, n):
            rows.append(a + (k / n) * (b - a))
            if times is not None:
                ts.append(times[i] + (k / n) * (times[i + 1] - times[i]))
        rows.append(b)
        if times is not None:
            ts.append(times[i + 1])
    return np.array(rows), (None if times is None else np.array(ts))


# ---------------------------------------------------------------------------- densifying
def test_densify_matches_a_plain_loop(rng):
    P = np.cumsum(rng.normal(size=(25, 4)), axis=0)
    P[7] = P[6]                                          # a zero-length segment keeps both vertices
    T = np.cumsum(rng.uniform(0.1, 1.0, 25))
    for step, channels in ((0.3, None), (0.07, (0, 1, 2)), (5.0, (3,))):
        dense, t = densify_polyline(P, step, channels=channels, times=T)
        ref, t_ref = loop_densify(P, step, channels, T)
        np.testing.assert_allclose(dense, ref, atol=1e-12)
        np.testing.assert_allclose(t, t_ref, atol=1e-12)
        np.testing.assert_allclose(densify_polyline(P, step, channels=channels), ref, atol=1e-12)
        sub = dense if channels is None else dense[:, list(channels)]
        assert np.linalg.norm(np.diff(sub, axis=0), axis=1).max() <= step + 1e-12
    # every vertex appears exactly (not recomputed), in order
    dense = densify_polyline(P, 0.3)
    idx = [int(np.flatnonzero((dense == p).all(axis=1))[0]) for p in P[[0, 3, 10, 24]]]
    assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(dense) - 1


def test_densify_edge_cases():
    one = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(densify_polyline(one, 0.1), one)
    d, t = densify_polyline(one, 0.1, times=[4.0])
    np.testing.assert_array_equal(d, one)
    np.testing.assert_array_equal(t, [4.0])
    with pytest.raises(InputError, match="step"):
        densify_polyline(one, 0.0)
    with pytest.raises(InputError, match="pieces"):
        subdivide(np.zeros((3, 2)), [1, 0])


def test_subdivide_matches_a_plain_loop(rng):
    R = rng.normal(size=(6, 3))
    pieces = np.array([1, 3, 2, 5, 1])
    ref = [R[0]]
    for i, n in enumerate(pieces):
        ref += [R[i] + (k / n) * (R[i + 1] - R[i]) for k in range(1, n)] + [R[i + 1]]
    np.testing.assert_allclose(subdivide(R, pieces), np.array(ref), atol=1e-12)
    assert len(subdivide(R, pieces)) == 1 + pieces.sum()


def test_segment_samples_match_a_loop(rng):
    A, B = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    pts = segment_samples(A, B, 0.1)
    n = pts.shape[1] - 1
    assert n == int(np.ceil(np.linalg.norm(B - A, axis=1).max() / 0.1))
    for i in range(5):
        for k in range(n + 1):
            np.testing.assert_allclose(pts[i, k], A[i] + (k / n) * (B[i] - A[i]), atol=1e-12)


# ---------------------------------------------------------------------------- segments
ELLS = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0], [2.0, 1.0, 0.5]], [[0.4, 0.2, 0.3], [0.3, 0.5, 0.2]],
                                   rpy=[[0.3, 0.1, 0.7], [0.0, -0.4, 0.2]])


def brute_segment_min(ells, a, b, n=20001):
    """Plain reference: (x - c)'P(x - c) - 1 at n points of the segment, the minimum over obstacles."""
    best = np.inf
    for s in np.linspace(0.0, 1.0, n):
        x = a + s * (b - a)
        for c, P in zip(ells.centers, ells.P):
            d = x - c
            best = min(best, float(d @ P @ d) - 1.0)
    return best


def test_segment_values_match_dense_sampling(rng):
    A = rng.uniform([-0.5, -1.0, -0.5], [3.0, 2.0, 1.0], (40, 3))
    B = rng.uniform([-0.5, -1.0, -0.5], [3.0, 2.0, 1.0], (40, 3))
    exact = segment_values(ELLS, A, B)
    for i in range(0, 40, 4):
        brute = brute_segment_min(ELLS, A[i], B[i], 2001)
        assert exact[i] <= brute + 1e-12                 # the exact minimum is below any sample
        assert exact[i] == pytest.approx(brute, abs=5e-3)
    clear = segments_clear(ELLS, A, B)
    assert 0 < clear.sum() < len(clear)                  # both outcomes exercised
    # a graze thinner than any sampling step: a segment tangent-close to an ellipsoid
    a, b = np.array([0.0, 0.0, 0.30001]), np.array([2.0, 0.0, 0.30001])
    sphere = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [0.3, 0.3, 0.3])
    assert segments_clear(sphere, a[None], b[None])[0]
    assert not segments_clear(sphere, a[None] - [0, 0, 2e-5], b[None] - [0, 0, 2e-5])[0]
    assert np.isinf(segment_values(EllipsoidSet.empty(), A, B)).all()


def test_segment_values_take_moving_obstacles_at_time_zero():
    moving = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [0.3, 0.3, 0.3],
                                         motions=[Motion.constant_velocity([0.0, 1.0, 0.0])])
    at_zero = EllipsoidSet.from_semi_axes(moving.centers_at(0.0, 1)[0], [0.3, 0.3, 0.3])
    A, B = np.array([[0.0, 0.1, 0.0]]), np.array([[2.0, 0.1, 0.0]])
    assert segment_values(moving, A, B)[0] == pytest.approx(segment_values(at_zero, A, B)[0], abs=1e-12)


# ---------------------------------------------------------------------------- points, profiles
def scene_keepouts():
    physical = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0], [0.0, 1.5, 0.0]], [[0.1, 0.1, 0.1], [0.2, 0.1, 0.15]],
                                           names=["part_0", "part_1"])
    printer = MeshKeepOuts([MeshObstacle.box((0.5,) * 3, (-1.0, 0.0, 0.0), name="printer")])
    return KeepOuts.build(physical, printer, Inflation(robot_radius=0.25, safety_factor=1.2))


def test_point_profiles_are_the_keepouts_clearance_per_obstacle(rng):
    keep = scene_keepouts()
    P = rng.uniform(-1.5, 1.5, (200, 3))
    prof = point_profiles(keep, P)
    assert list(prof) == ["part_0", "part_1", "printer"]
    np.testing.assert_allclose(np.min(np.stack(list(prof.values())), axis=0), keep.clearance(P), atol=1e-12)
    np.testing.assert_array_equal(points_free(keep, P), keep.is_free(P))
    for i, name in enumerate(keep.ellipsoids.names):       # each obstacle on its own (plain loop)
        for p, c in zip(P[:20], prof[name][:20]):
            d = p - keep.ellipsoids.centers[i]
            q = float(d @ keep.ellipsoids.P[i] @ d)
            assert c == pytest.approx((np.sqrt(q) - 1.0) * keep.ellipsoids.semi_axes[i, 0], abs=1e-12)


def test_ball_profiles_follow_the_ball_rule(rng):
    keep = scene_keepouts()
    centers = rng.uniform(-1.2, 1.2, (30, 2, 3))
    radii = np.array([0.05, 0.12])
    prof = ball_profiles(keep, centers, radii)
    for i, name in enumerate(keep.physical.names):
        for n in range(30):
            ref = min(_one_clearance(keep, i, r, centers[n, k]) for k, r in enumerate(radii))
            assert prof[name][n] == pytest.approx(ref, abs=1e-12)
    for n in range(30):
        ref = min(float(keep.meshes.clearance(centers[n, k], r)) for k, r in enumerate(radii))
        assert prof["printer"][n] == pytest.approx(ref, abs=1e-9)
    with pytest.raises(InputError, match="KeepOuts"):
        ball_profiles(keep.ellipsoids, centers, radii)


def _one_clearance(keep, i, radius, point):
    """Obstacle i alone: its physical shape times the safety factor, grown by the ball, as a point test."""
    one = EllipsoidSet(keep.physical.centers[i:i + 1], keep.physical.P[i:i + 1])
    return float(one.scaled(keep.inflation.safety_factor).inflated(radius).clearance(point))


def test_sampling_step_rules():
    keep = scene_keepouts()
    smallest = keep.smallest_length()
    assert sampling_step(keep) == pytest.approx(0.25 * smallest)
    assert sampling_step(keep, at_most=0.01) == 0.01
    assert sampling_step(None) == 0.05 and sampling_step(EllipsoidSet.empty(), at_most=0.02) == 0.02
    assert sampling_step(keep, 0.5, at_most=0.1) == pytest.approx(min(0.5 * smallest, 0.1))


# ---------------------------------------------------------------------------- the report
def test_report_from_profiles_minima_worst_sample_and_dict():
    profiles = {"base": {"a": np.array([0.3, 0.2, 0.4]), "b": np.array([0.5, 0.6, 0.1])},
                "arm": {"a": np.array([0.25, -0.05, 0.3])}}
    rep = ClearanceReport.from_profiles(profiles, 3, 0.01)
    assert rep.per_body == {"base": {"a": 0.2, "b": 0.1}, "arm": {"a": -0.05}}
    assert rep.per_keepout == {"a": -0.05, "b": 0.1}
    assert rep.minimum == -0.05 and rep.worst_index == 1 and not rep.ok
    assert rep.closest == "a" and rep.closest_body == "arm" and rep.body_minimum("base") == 0.1
    d = rep.as_dict()
    assert d["min_clearance_m"] == -0.05 and d["clear"] is False and d["samples"] == 3
    assert d["base_m"] == 0.1 and d["arm_m"] == -0.05 and d["part_m"] is None
    assert d["resolution_m"] == 0.01 and d["worst_sample"] == 1
    empty = ClearanceReport({}, 5)
    assert empty.ok and np.isinf(empty.minimum) and empty.closest is None and empty.worst_index == -1


def test_polyline_clearance_matches_brute_force():
    keep = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [[0.3, 0.2, 0.4]])
    P = np.array([[0.0, 0.25, 0.0], [2.0, 0.25, 0.0], [2.0, 1.0, 0.0]])
    rep = polyline_clearance(P, keep)
    assert rep.ok and rep.resolution == pytest.approx(0.05)
    # brute force: 1 mm steps, plain loop over the same clearance bound
    pts = [p + s * (q - p) for p, q in zip(P[:-1], P[1:]) for s in np.linspace(0, 1, 2001)]
    brute = min(float(keep.clearance(np.asarray(x))) for x in pts)
    assert rep.minimum == pytest.approx(brute, abs=2e-3)
    dense = densify_polyline(P, rep.resolution)
    assert rep.samples == len(dense)
    assert float(keep.clearance(dense[rep.worst_index])) == pytest.approx(rep.minimum, abs=1e-12)
    assert not polyline_clearance(np.array([[0.0, 0.1, 0.0], [2.0, 0.1, 0.0]]), keep).ok
    assert polyline_clearance(P, None).ok


def test_polyline_clearance_of_moving_keepouts_uses_the_times():
    """A ball crossing the path: with times the robot passes before it arrives; without times the
    keep-out is taken where it starts (on the path)."""
    moving = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [0.2, 0.2, 0.2],
                                         motions=[Motion(np.array([0.0, 10.0]), np.array([[0, 0, 0], [0, 5.0, 0]]))])
    P = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert not polyline_clearance(P, moving).ok
    assert polyline_clearance(P, moving, times=[100.0, 101.0]).ok       # long gone by then
    assert not polyline_clearance(P, moving, times=[0.0, 0.1]).ok
