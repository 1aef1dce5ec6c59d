"""LTV-LQR tracking: small tracking error on the robot, bounds, gains against a plain reference."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.control import TrackingWeights, make_controller
from ompl_lqr.control.lqr_tracking import LQRTracking
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.lqr import dlqr
from ompl_lqr.model.examples import double_integrator, planar_rigid_body
from ompl_lqr.model.limits import ActuatorLimits


@pytest.fixture(scope="module")
def robot_reference(astrobee):
    goal = astrobee.hover_state((0.5, 0.25, 0.1), (0.0, 0.0, 0.3), (0.5, 0.0))
    return rest_to_rest_reference(astrobee, astrobee.hover_state(), goal, 8.0, 0.1)


def test_tracks_robot_reference_from_an_offset(astrobee, robot_reference):
    ctrl = make_controller("lqr", astrobee)
    assert isinstance(ctrl, LQRTracking)
    x0 = robot_reference.x[0].copy()
    x0[:3] += [0.05, -0.03, 0.02]
    log = simulate(astrobee, ctrl, robot_reference, x0, duration=10.0)
    err = log.tracking_error()
    assert err[0] > 0.06 and err[50:].max() < 0.01 and err[-1] < 2e-3
    joints = astrobee.layout.joints
    assert np.abs(log.x[-1, joints] - robot_reference.x[-1, joints]).max() < 1e-2
    assert set(log.status) == {"ok"}
    assert astrobee.limits.contains(log.u)


def test_exact_reference_is_followed_without_correction(astrobee, robot_reference):
    """On the reference itself the policy returns (almost) the feed-forward input."""
    ctrl = make_controller("lqr", astrobee)
    ctrl.reset(robot_reference, robot_reference.x[0])
    for k in (0, 20, 50):
        u, info = ctrl.step(robot_reference.t[k], robot_reference.x[k])
        assert np.abs(u - robot_reference.u[k]).max() < 0.05 * np.abs(robot_reference.u).max() + 1e-6


def test_far_from_the_end_gains_approach_the_dare_gain():
    """On an LTI system the time-varying gains at the start of a long horizon equal dlqr's."""
    sys = double_integrator(2)
    ref = rest_to_rest_reference(sys, np.zeros(4), np.r_[1.0, -1.0, 0, 0], 20.0, 0.1)
    w = TrackingWeights(np.eye(4), 0.5 * np.eye(2))
    ctrl = make_controller("lqr", sys, weights=w)
    ctrl.reset(ref, ref.x[0])
    A, B = ctrl.problem.model.jacobians(np.zeros(4), np.zeros(2))
    K = dlqr(A, B, w.Q, w.R).K
    assert np.allclose(ctrl.gain(0), K, atol=1e-8)
    assert np.allclose(ctrl.gain(10_000), K, atol=1e-8)


def test_input_bounds_are_enforced_and_flagged():
    sys = planar_rigid_body()
    ref = rest_to_rest_reference(sys, np.zeros(6), np.r_[0.4, 0.2, 0.3, 0, 0, 0], 6.0, 0.1)
    limits = ActuatorLimits.symmetric([0.3, 0.3], [0.05])
    ctrl = make_controller("lqr", sys, limits=limits)
    x0 = np.r_[-0.3, 0.2, 0.0, 0, 0, 0]
    log = simulate(sys, ctrl, ref, x0, limits=limits, saturate=False, duration=15.0)
    assert limits.contains(log.u)
    assert any("saturated" in f for f in log.flags)
    assert log.tracking_error(slice(0, 2))[-1] < 0.02
