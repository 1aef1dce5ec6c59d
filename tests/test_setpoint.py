"""The LQR set-point tracker (control/setpoint.py): its gain against scipy's Riccati solution, the
closed loop against a plain re-simulation, the binned gain cache and hover set-points."""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from ompl_lqr.control.setpoint import SetpointTracker, hover_setpoint
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.model.limits import ActuatorLimits


def test_gain_is_the_riccati_gain_of_the_linearised_model():
    di = double_integrator(2)
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), np.diag([1.0, 2.0])
    tracker = SetpointTracker(di, h=0.05, Q=Q, R=R)
    r = np.array([0.4, -0.3, 0.0, 0.0])
    A, B = tracker.model.jacobians(r, np.zeros(2))
    S = solve_discrete_are(A, B, Q, R)
    K_ref = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    np.testing.assert_allclose(tracker.gain(r), K_ref, atol=1e-8)


def test_steer_is_the_clipped_closed_loop_of_the_model():
    di = double_integrator(1)
    limits = ActuatorLimits(np.array([-0.2]), np.array([0.2]))
    tracker = SetpointTracker(di, h=0.05, Q=np.diag([10.0, 1.0]), limits=limits)
    target = np.array([1.0, 0.0])
    xs, us, reached = tracker.steer(np.zeros(2), target, tol=1e-3, max_steps=2000)
    assert reached and np.max(np.abs(xs[-1] - target)) <= 1e-3
    assert np.max(np.abs(xs[-2] - target)) > 1e-3               # it stops at the first state within tol
    K = tracker.gain(target)
    x = np.zeros(2)
    for k in range(len(us)):                                      # plain loop: clip(K (x - r)), one RK4 step
        u = np.clip(K @ (x - target), -0.2, 0.2)
        np.testing.assert_allclose(us[k], u, atol=1e-12)
        x = tracker.model.step(x, u)
        np.testing.assert_allclose(xs[k + 1], x, atol=1e-12)
    assert np.isclose(np.abs(us), 0.2).any()                     # the limit was active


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


def test_hover_setpoint_keeps_unlisted_coordinates_and_zeroes_rates():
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
