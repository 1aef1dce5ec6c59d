"""LQR re-timing: the closed loop through waypoints on the double integrator and the robot (12
planned base states, arm held), set-points independent of the sampling density, the retries around
a keep-out, the step budget and the re-timed cost."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.control.setpoint import SetpointTracker
from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.model.state_map import StateMap
from ompl_lqr.planning.retiming import RetimingOptions, densify, retime_path, trajectory_cost
from ompl_lqr.scene.clearance import densify_polyline, polyline_clearance
from ompl_lqr.scene.ellipsoid import EllipsoidSet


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
    dense = densify_polyline(path[:, :2], 0.01)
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
    smap = StateMap.robot_base(astrobee.layout, astrobee.hover_state((0, 0, 0), (0, 0, 0), [0.3, -0.2]))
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


def test_retime_around_a_keepout_stays_clear():
    keep = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [[0.3, 0.3, 0.3]])
    di = double_integrator(3)
    tracker = SetpointTracker(di, h=0.05, Q=np.diag([10.0] * 3 + [1.0] * 3), R=np.eye(3))
    corner = np.array([[0, 0, 0], [0.6, 0.45, 0], [1.4, 0.45, 0], [2, 0, 0]], float)
    path = np.hstack([corner, np.zeros_like(corner)])
    res = retime_path(tracker, path, RetimingOptions(channels=(0, 1, 2), advance_tol=0.5, spacing=0.1),
                      keepouts=keep)
    assert res.min_clearance >= 0.0
    assert res.min_clearance == pytest.approx(polyline_clearance(res.trajectory.x[:, :3], keep).minimum)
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
    tracker = di_tracker()
    corners = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [2, 1, 0, 0]], float)
    dense = densify_polyline(corners, 0.01, channels=(0, 1))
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


def test_retiming_keeps_the_start_time_and_does_not_retry_a_moving_keep_out():
    """The re-timed trajectory runs on the plan's clock (start_time); a keep-out that crosses the
    flight is reported (a negative clearance at the flown times) without retries, which would only
    slow the flight down; a static keep-out met still triggers the retries."""
    from ompl_lqr.scene.ellipsoid import Motion
    di = double_integrator(3)
    tracker = SetpointTracker(di, h=0.05, Q=np.diag([10.0] * 3 + [1.0] * 3), R=np.eye(3))
    path = np.zeros((2, 6))
    path[1, 0] = 2.0
    opts = RetimingOptions(channels=(0, 1, 2), retries=3)
    late = retime_path(tracker, path, opts, start_time=5.0)
    ref = retime_path(tracker, path, opts)
    assert late.trajectory.t[0] == 5.0 and late.waypoint_times[0] == 5.0
    np.testing.assert_allclose(late.trajectory.t - 5.0, ref.trajectory.t, atol=1e-12)
    np.testing.assert_array_equal(late.trajectory.x, ref.trajectory.x)
    # a ball that sits on the line when the flight passes x = 1, and nowhere near it at t = 0
    mid = ref.trajectory.t[np.argmax(ref.trajectory.x[:, 0] >= 1.0)]
    crossing = EllipsoidSet.from_semi_axes([[1.0, -0.5 * mid, 0.0]], [0.2, 0.2, 0.2],
                                           motions=(Motion.constant_velocity([0.0, 0.5, 0.0]),))
    hit = retime_path(tracker, path, opts, keepouts=crossing)
    assert hit.min_clearance < 0 and hit.attempts == 1
    assert hit.min_clearance == pytest.approx(polyline_clearance(hit.trajectory.x[:, :3], crossing, hit.trajectory.t).minimum)
    still = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [0.2, 0.2, 0.2])
    assert retime_path(tracker, path, opts, keepouts=still).attempts == 4
