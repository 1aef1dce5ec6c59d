"""LQR re-timing: settling-time definition on known responses, the closed loop through waypoints on
the double integrator and the robot (12 planned base states, arm held), dense keep-out checks."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import lambertw

from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.model.system import DynamicsFunction
from ompl_lqr.planning.retiming import (PlannedStateMap, RetimingOptions, SetpointTracker, dense_clearance,
                                        densify, retime_path, settling_time, trajectory_cost)
from ompl_lqr.scene.ellipsoid import EllipsoidSet


# ---------------------------------------------------------------- settling time on known responses
def test_settling_time_first_order():
    tau = 0.7
    t = np.linspace(0.0, 10.0, 20001)
    y = 1.0 - np.exp(-t / tau)
    ts = settling_time(t, y[:, None], [1.0], atol=0.0)
    assert ts == pytest.approx(tau * np.log(50.0), abs=1e-5)


def test_settling_time_first_order_sampled_coarsely_is_within_the_interpolation_error():
    """x(t) = x0 + (g - x0)(1 - e^{-(t - t0)/tau}) settles (2 %) at tau ln 50 after t0, for a step up or
    down. Sampled every dt on a grid that does not hit that instant, the linear interpolation of the
    convex |e(t)| crosses the band late by at most dt^2 e^{dt/tau} / (8 tau) (chord error over
    slope); reporting the first sample inside instead would be off by up to dt. Two channels: the
    slower one decides."""
    dt, t0 = 0.05, 3.0
    t = t0 + dt * (np.arange(200) + 0.37)
    taus, x0, goal = np.array([0.7, 0.3]), np.array([2.0, -1.0]), np.array([-1.0, 4.0])
    x = x0 + (goal - x0) * (1.0 - np.exp(-(t[:, None] - t0) / taus))
    exact = taus * np.log(50.0) - (t[0] - t0)          # counted from t[0], the first sample
    bound = dt**2 * np.exp(dt / taus) / (8 * taus)
    for j in range(2):
        ts = settling_time(t, x[:, [j]], goal[[j]], x_start=x0[[j]], atol=0.0)
        assert exact[j] <= ts <= exact[j] + bound[j]
        first_inside = t[np.argmax(np.abs(x[:, j] - goal[j]) <= 0.02 * abs(goal[j] - x0[j]))] - t[0]
        assert first_inside - ts > 10 * bound[j]        # this grid puts the first sample inside well past it
    assert settling_time(t, x, goal, x_start=x0, atol=0.0) == max(
        settling_time(t, x[:, [j]], goal[[j]], x_start=x0[[j]], atol=0.0) for j in range(2))


def test_settling_time_critically_damped_double_integrator():
    """Closed loop u = -w^2 (p - 1) - 2 w v on p'' = u: p(t) = 1 - (1 + w t) e^{-w t}; the 2 % settling
    time solves (1 + w T) e^{-w T} = 0.02, in closed form w T = -1 - W_{-1}(-0.02 / e) (Lambert W,
    lower branch: w T = 5.8339...). Simulated with our RK4 at h = 1 ms."""
    w = 2.0
    closed = DynamicsFunction(lambda x, u: np.array([x[1], -w * w * (x[0] - 1.0) - 2 * w * x[1]]), 2, 1)
    model = DiscreteModel(closed, 1e-3)
    xs = model.rollout([0.0, 0.0], np.zeros((8000, 1)))
    t = np.arange(len(xs)) * 1e-3
    exact = float(np.real(-1.0 - lambertw(-0.02 / np.e, -1))) / w
    assert settling_time(t, xs, [1.0, 0.0], channels=[0], atol=0.0) == pytest.approx(exact, abs=2e-6)


def test_settling_time_oscillation_uses_the_last_exit():
    t = np.linspace(0, 20, 40001)
    zeta, wn = 0.2, 1.5
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    ts = settling_time(t, y[:, None], [1.0], atol=0.0)
    after = t >= ts + 1e-3
    assert np.all(np.abs(y[after] - 1) <= 0.02)
    assert np.any(np.abs(y[(t < ts) & (t > ts - 0.05)] - 1) > 0.0199)   # it was just outside before
    assert ts > 4.0 / (zeta * wn) * 0.8   # near the envelope estimate 4 / (zeta wn) = 13.3 s


def test_settling_time_never_settled_is_inf_and_floor_band():
    t = np.linspace(0, 1, 11)
    assert settling_time(t, t[:, None], [2.0]) == float("inf")
    # a channel that does not move is judged by the absolute floor, not by a zero-width band
    x = np.column_stack([1 - np.exp(-5 * t), np.full_like(t, 0.003)])
    assert np.isfinite(settling_time(t, x, [1.0, 0.0], atol=0.01))
    with pytest.raises(InputError, match="fraction"):
        settling_time(t, x, [1.0, 0.0], fraction=2.0)


# ---------------------------------------------------------------- re-timing
def di_tracker(dim=2):
    di = double_integrator(dim)
    return SetpointTracker(di, h=0.05, Q=np.diag([10.0] * dim + [1.0] * dim), R=np.eye(dim))


def test_densify_bounds_the_step():
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.37]])
    D = densify(W, 0.1)
    assert np.max(np.abs(np.diff(D, axis=0))) <= 0.1 + 1e-12
    np.testing.assert_allclose(D[0], W[0])
    np.testing.assert_allclose(D[-1], W[-1])
    assert any(np.allclose(d, W[1]) for d in D)


def test_retime_double_integrator_reaches_goal():
    tracker = di_tracker()
    path = np.array([[0, 0, 0, 0], [1, 0, 0.3, 0], [1, 1, 0, 0], [2, 1, 0, 0]], float)
    res = retime_path(tracker, path, RetimingOptions(channels=(0, 1)))
    traj = res.trajectory
    assert res.reached and traj.kind == "retimed"
    assert np.all(np.diff(traj.t) > 0)
    np.testing.assert_allclose(traj.x[-1], [2, 1, 0, 0], atol=1e-3)
    assert traj.u.shape == (len(traj.t), 2)
    assert 0 < res.settling_time < traj.duration
    assert np.all(np.diff(res.waypoint_times) >= 0)
    # the closed loop is the model's: re-simulate the stored inputs
    xs = tracker.model.rollout(traj.x[0], traj.u[:-1])
    np.testing.assert_allclose(xs, traj.x, atol=1e-9)
    # the response follows the path: never far from the polyline of waypoints (look-ahead bound)
    from ompl_lqr.planning.smoothing import interpolate_polyline
    dense = interpolate_polyline(path[:, :2], 0.01)
    dist = np.min(np.linalg.norm(traj.x[:, None, :2] - dense[None], axis=2), axis=1)
    assert dist.max() < 0.25


def test_retime_schedule_advances_on_time():
    tracker = di_tracker(1)
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    res = retime_path(tracker, path, RetimingOptions(channels=(0,), spacing=0.25, schedule=0.5))
    np.testing.assert_allclose(np.diff(res.waypoint_times)[1:], 0.5, atol=0.05 + 1e-9)
    assert res.waypoint_times[0] == res.waypoint_times[1] == 0.0
    assert res.reached


def test_retime_robot_base_path_arm_held(astrobee):
    smap = PlannedStateMap.robot_base(astrobee, joints=[0.3, -0.2])
    base = np.zeros((3, 12))
    base[1, :3], base[2, :3] = [0.4, 0.2, 0.0], [0.8, 0.2, 0.1]
    base[2, 5] = 0.3                                           # yaw at the goal
    Q = np.diag(np.r_[np.full(8, 10.0), np.full(8, 1.0)])
    tracker = SetpointTracker(astrobee, h=0.1, Q=Q, R=np.eye(8), limits=astrobee.limits)
    res = retime_path(tracker, smap.embed(base), RetimingOptions(channels=tuple(range(8)), spacing=0.1))
    traj = res.trajectory
    assert res.reached and np.all(np.diff(traj.t) > 0)
    np.testing.assert_allclose(smap.project(traj.x[-1]), base[-1], atol=2e-3)
    np.testing.assert_allclose(traj.x[:, 6:8], np.broadcast_to([0.3, -0.2], (len(traj), 2)), atol=0.05)
    assert np.all(traj.u[:-1] <= astrobee.limits.upper + 1e-12)
    assert np.all(traj.u[:-1] >= astrobee.limits.lower - 1e-12)


def test_planned_state_map_round_trip(astrobee):
    smap = PlannedStateMap.robot_base(astrobee, joints=[0.1, 0.2])
    s = np.arange(24.0).reshape(2, 12)
    x = smap.embed(s)
    assert x.shape == (2, 16)
    np.testing.assert_array_equal(smap.project(x), s)
    np.testing.assert_array_equal(x[:, 6:8], [[0.1, 0.2]] * 2)


def test_dense_clearance_matches_brute_force():
    keep = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [[0.3, 0.2, 0.4]])
    P = np.array([[0.0, 0.25, 0.0], [2.0, 0.25, 0.0], [2.0, 1.0, 0.0]])
    rep = dense_clearance(P, keep)
    assert rep.free and rep.resolution == pytest.approx(0.05)
    # brute force: 1 mm steps, plain loop over the same clearance bound
    pts = [p + s * (q - p) for p, q in zip(P[:-1], P[1:]) for s in np.linspace(0, 1, 2001)]
    brute = min(float(keep.clearance(np.asarray(x))) for x in pts)
    assert rep.min_clearance == pytest.approx(brute, abs=2e-3)
    assert not dense_clearance(np.array([[0.0, 0.1, 0.0], [2.0, 0.1, 0.0]]), keep).free


def test_retime_around_a_keepout_stays_clear():
    keep = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [[0.3, 0.3, 0.3]])
    di = double_integrator(3)
    tracker = SetpointTracker(di, h=0.05, Q=np.diag([10.0] * 3 + [1.0] * 3), R=np.eye(3))
    corner = np.array([[0, 0, 0], [0.6, 0.45, 0], [1.4, 0.45, 0], [2, 0, 0]], float)
    path = np.hstack([corner, np.zeros_like(corner)])
    res = retime_path(tracker, path, RetimingOptions(channels=(0, 1, 2), advance_tol=0.5, spacing=0.1),
                      keepouts=keep)
    assert res.min_clearance >= 0.0
    assert res.min_clearance == pytest.approx(dense_clearance(res.trajectory.x[:, :3], keep).min_clearance)
    assert res.reached


def test_trajectory_cost_matches_loop():
    tracker = di_tracker(1)
    res = retime_path(tracker, np.array([[0.0, 0.0], [1.0, 0.0]]), RetimingOptions(channels=(0,)))
    tr = res.trajectory
    Q, R = np.diag([2.0, 0.5]), np.array([[0.3]])
    ref = sum((tr.t[k + 1] - tr.t[k]) * (0.5 * (tr.x[k] - [1, 0]) @ Q @ (tr.x[k] - [1, 0]) + 0.5 * tr.u[k] @ R @ tr.u[k])
              for k in range(len(tr) - 1))
    effort = sum((tr.t[k + 1] - tr.t[k]) * float(tr.u[k] @ tr.u[k]) for k in range(len(tr) - 1))
    c = trajectory_cost(tr, [1.0, 0.0], Q, R)
    assert c["lqr_cost"] == pytest.approx(ref) and c["control_effort"] == pytest.approx(effort)


# ---------------------------------------------------------------- density-independent set-points, budget
def test_hover_setpoint_keeps_unlisted_coordinates_and_zeroes_rates():
    from ompl_lqr.planning.retiming import hover_setpoint
    x = np.arange(1.0, 17.0)                     # 16-state robot layout: 8 coordinates, 8 rates
    start = -np.ones(16)
    r = hover_setpoint(x, (0, 1, 2))             # only positions listed
    np.testing.assert_array_equal(r[:8], x[:8])  # attitude and joints kept (they used to become 0)
    np.testing.assert_array_equal(r[8:], 0.0)
    r = hover_setpoint(x, (0, 1, 2), hold=start)
    np.testing.assert_array_equal(r[:3], x[:3])
    np.testing.assert_array_equal(r[3:8], start[3:8])   # unlisted coordinates held at the start value
    np.testing.assert_array_equal(r[8:], 0.0)
    np.testing.assert_array_equal(hover_setpoint(x, None), x)


def test_simplify_polyline_against_brute_force_distance():
    from ompl_lqr.planning.retiming import simplify_polyline
    rng = np.random.default_rng(3)
    P = np.cumsum(rng.normal(size=(60, 2)) * [1.0, 0.05], axis=0)
    for tol in (0.01, 0.1, 0.5):
        S = simplify_polyline(P, tol)
        np.testing.assert_array_equal(S[0], P[0])
        np.testing.assert_array_equal(S[-1], P[-1])
        # every dropped vertex within tol of the kept polyline (plain loop over segments)
        for p in P:
            d = min(np.linalg.norm(p - (a + np.clip((p - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0, 1) * (b - a)))
                    for a, b in zip(S[:-1], S[1:]))
            assert d <= tol + 1e-12
    assert len(simplify_polyline(P, 0.5)) < len(simplify_polyline(P, 0.01)) <= len(P)


def test_retiming_does_not_depend_on_sampling_density():
    """The same polyline sampled every 1 cm or only at its corners gives the same re-timed cost."""
    from ompl_lqr.planning.smoothing import interpolate_polyline
    tracker = di_tracker()
    corners = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [2, 1, 0, 0]], float)
    dense = interpolate_polyline(corners, 0.01, (0, 1))
    dense[1:-1, 2:] = 0.3                        # velocities along the dense path are ignored (hover set-points)
    opts = RetimingOptions(channels=(0, 1), spacing=0.05)
    a = retime_path(tracker, corners, opts)
    b = retime_path(tracker, dense, opts)
    assert a.reached and b.reached
    np.testing.assert_allclose(b.waypoints, a.waypoints, atol=1e-9)
    ca = trajectory_cost(a.trajectory, corners[-1], np.eye(4), np.eye(2))["lqr_cost"]
    cb = trajectory_cost(b.trajectory, corners[-1], np.eye(4), np.eye(2))["lqr_cost"]
    assert cb == pytest.approx(ca, rel=1e-9)


def test_retiming_step_budget_is_a_clear_failure():
    tracker = di_tracker(1)
    res = retime_path(tracker, np.array([[0.0, 0.0], [5.0, 0.0]]), RetimingOptions(channels=(0,), max_steps=20))
    assert not res.reached and res.status == "step_budget" and res.steps == 20
    assert len(res.trajectory) == 21


def test_gain_cache_key_bins_only_the_given_channels():
    di = double_integrator(1)
    exact = SetpointTracker(di, h=0.05)
    binned = SetpointTracker(di, h=0.05, gain_channels=(1,), gain_resolution=0.1)
    refs = [np.array([p, 0.0]) for p in np.linspace(0, 1, 50)]
    for r in refs:
        exact.gain(r)
        binned.gain(r)
    assert len(exact._gains) == 50 and len(binned._gains) == 1
    np.testing.assert_allclose(binned.gain(refs[7]), exact.gain(refs[7]))   # affine model: same K


def test_track_reference_follows_a_timed_trajectory():
    from ompl_lqr.planning.retiming import track_reference
    from ompl_lqr.trajectory import Trajectory
    tracker = di_tracker(1)
    model = DiscreteModel(double_integrator(1), 0.05)
    us = np.r_[np.full(20, 0.5), np.full(20, -0.5)][:, None]
    xs = model.rollout([0.0, 0.0], us)               # a feasible rest-to-rest reference
    ref = Trajectory(0.05 * np.arange(len(xs)), xs, np.vstack([us, [[0.0]]]), {})
    res = track_reference(tracker, ref, RetimingOptions(channels=(0,), final_tol=1e-3))
    assert res.reached and res.status == "reached"
    n = len(xs)
    np.testing.assert_allclose(res.trajectory.x[:n], xs, atol=1e-9)   # feed-forward + zero error: exact
    np.testing.assert_allclose(res.trajectory.x[-1], [xs[-1, 0], 0.0], atol=1e-3)
