"""SO(3) maps of the so3 attitude form against pinocchio, scipy and CasADi's AD (references)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from ompl_lqr.model import so3

LENGTHS = [0.0, 1e-7, 1e-3, 0.09, 0.11, 0.7, 2.0, 3.1, 4.0, 1.9 * np.pi]


def _vectors(rng, lengths=LENGTHS):
    for t in lengths:
        d = rng.normal(size=3)
        yield d / np.linalg.norm(d) * t


def test_exp_and_log_match_scipy_and_pinocchio(rng):
    for phi in _vectors(rng, [t for t in LENGTHS if t < np.pi]):
        R = so3.exp3(phi)
        assert np.allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)
        assert np.allclose(so3.log3(R), phi, atol=1e-9)
        sym = np.array(ca.Function("e", [x := ca.SX.sym("x", 3)], [so3.exp3(x)])(phi))
        assert np.allclose(sym, pin.exp3(phi), atol=1e-14)


def test_right_jacobian_and_its_inverse_match_pinocchio(rng):
    for phi in _vectors(rng, [t for t in LENGTHS if t < 3.0]):
        assert np.allclose(so3.right_jacobian(phi), pin.Jexp3(phi), atol=1e-12)
        assert np.allclose(so3.right_jacobian_inverse(phi), pin.Jlog3(pin.exp3(phi)), atol=1e-12)
    for phi in _vectors(rng):            # beyond pi too (pinocchio's log3 takes the short branch)
        assert np.allclose(so3.right_jacobian_inverse(phi) @ so3.right_jacobian(phi), np.eye(3), atol=1e-11)


def test_right_jacobian_is_the_derivative_of_exp(rng):
    """exp(phi + d) = exp(phi) exp(Jr d) to first order (central differences)."""
    for phi in _vectors(rng, [0.3, 2.0, 4.0]):
        Jr, R, h = so3.right_jacobian(phi), so3.exp3(phi), 1e-6
        for i in range(3):
            d = np.eye(3)[i] * h
            diff = pin.log3(R.T @ so3.exp3(phi + d)) - pin.log3(R.T @ so3.exp3(phi - d))
            assert np.allclose(diff / (2 * h), Jr[:, i], atol=1e-8)


def test_chart_rate_jacobian_matches_casadi_ad(rng):
    x, w = ca.SX.sym("x", 3), ca.SX.sym("w", 3)
    rate = so3.chart_rate(x, w)
    fun = ca.Function("j", [x, w], [rate, ca.jacobian(rate, x)])
    for phi in _vectors(rng):
        omega = rng.normal(size=3)
        value, jac = (np.array(m) for m in fun(phi, omega))
        assert np.allclose(value.ravel(), so3.chart_rate(phi, omega), atol=1e-12)
        assert np.allclose(jac, so3.chart_rate_jacobian(phi, omega), atol=1e-9)


def test_chart_kinematics_integrate_a_constant_body_rate_exactly():
    """RK4 of phi_dot = Jr^-1 omega through |phi| = pi: exp(phi(t)) = exp(phi0) exp(omega t)."""
    phi0, omega = np.array([0.4, -0.3, 0.9]), np.array([0.5, 0.8, -0.2])
    from ompl_lqr.model.discretize import rk4_step

    phi, h = phi0.copy(), 0.01
    for _ in range(500):                     # 5 s at |omega| = 0.96 rad/s: |phi| passes pi
        phi = rk4_step(lambda p, w: so3.chart_rate(p, w), phi, omega, h)
    assert np.linalg.norm(phi) > np.pi
    assert np.allclose(so3.exp3(phi), so3.exp3(phi0) @ pin.exp3(omega * 5.0), atol=1e-9)


def test_shadow_and_nearest_branch_keep_the_rotation(rng):
    for phi in _vectors(rng, [1.6 * np.pi, 1.99 * np.pi]):
        short = so3.shadow(phi)
        assert np.linalg.norm(short) < np.pi
        assert np.allclose(so3.exp3(short), so3.exp3(phi), atol=1e-12)
        assert np.allclose(so3.nearest_rotation_vector(short, phi), phi, atol=1e-12)
    phi = np.array([0.0, 1.0, 0.0])
    assert so3.shadow(phi) is not None and np.array_equal(so3.shadow(phi), phi)


@pytest.mark.parametrize("hint", [1.0, -1.0])
def test_geodesic_ends_at_the_goal_and_turns_the_hinted_way(hint):
    R1 = pin.exp3(np.array([0.0, np.pi, 0.0]))
    s = np.linspace(0, 1, 5)
    Rs, omega, omega_dot = so3.geodesic(np.eye(3), R1, s, np.ones(5), np.zeros(5), hint=[0, hint, 0])
    assert np.allclose(Rs[-1], R1, atol=1e-12) and np.allclose(Rs[0], np.eye(3))
    assert np.sign(omega[0, 1]) == hint and np.allclose(omega_dot, 0.0)
    assert all(np.allclose(R.T @ R, np.eye(3), atol=1e-12) for R in Rs)
