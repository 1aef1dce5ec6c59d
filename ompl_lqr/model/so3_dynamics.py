"""The free-flyer + arm dynamics in the SO(3) attitude form (``RobotModel(attitude="so3")``).

State (see :mod:`.layout`): x = [p (world), phi (rotation vector, R = C exp(phi) with C the chart
centre), q (joints), p_dot (world), omega (BODY angular velocity), q_dot]. The base's multibody
dynamics are pinocchio's ABA on its free-flyer (q, v) with v = [R' p_dot, omega, q_dot], so

    p_ddot = R (a_lin + omega x v_lin),   omega_dot = a_ang,   phi_dot = Jr(phi)^-1 omega

and the Jacobians chain pinocchio's analytical ABA derivatives through R = C exp(phi)
(d(tangent of q)/d(phi) = Jr(phi)) and the chart kinematics (:func:`.so3.chart_rate_jacobian`).
Nothing here is singular for |phi| < 2 pi; :meth:`RobotModel.wrap_state` keeps |phi| <= 1.5 pi.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from . import so3
from .aba_chain import chained_aba_derivatives


def rotation(robot, phi) -> np.ndarray:
    """Body-to-world rotation of chart coordinates ``phi``."""
    return robot.chart_centre @ pin.exp3(np.asarray(phi, dtype=float))


def to_pinocchio(robot, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lay = robot.layout
    R = rotation(robot, x[lay.attitude])
    q = np.concatenate([x[lay.position], pin.Quaternion(R).coeffs(), x[lay.joints]])
    v = np.concatenate([R.T @ x[lay.linear_velocity], x[lay.attitude_rate], x[lay.joint_rates]])
    return q, v


def from_pinocchio(robot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    R = pin.Quaternion(q[3:7] / np.linalg.norm(q[3:7])).toRotationMatrix()
    phi = so3.log3(robot.chart_centre.T @ R)
    return np.concatenate([q[:3], phi, q[7:], R @ v[:3], v[3:6], v[6:]])


def f(robot, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    lay = robot.layout
    phi = x[lay.attitude]
    R = rotation(robot, phi)
    vlin, omega = R.T @ x[lay.linear_velocity], x[lay.attitude_rate]
    q = np.concatenate([x[lay.position], pin.Quaternion(R).coeffs(), x[lay.joints]])
    v = np.concatenate([vlin, omega, x[lay.joint_rates]])
    a = pin.aba(robot.pin_model, robot.data, q, v, u)
    xdot = np.empty(robot.nx)
    xdot[lay.position] = x[lay.linear_velocity]
    xdot[lay.attitude] = so3.chart_rate(phi, omega)
    xdot[lay.joints] = x[lay.joint_rates]
    xdot[lay.linear_velocity] = R @ (a[:3] + so3.cross(omega, vlin))
    xdot[lay.attitude_rate] = a[3:6]
    xdot[lay.joint_rates] = a[6:]
    return xdot


def jacobians(robot, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lay, nx, nv = robot.layout, robot.nx, robot.layout.n_coords
    ia, il, iw = lay.attitude, lay.linear_velocity, lay.attitude_rate
    phi, omega = x[ia], x[iw]
    R = rotation(robot, phi)
    Jr = so3.right_jacobian(phi)
    q, v = to_pinocchio(robot, x)
    vlin = v[:3]

    # d(tangent of q)/dx and dv/dx (pinocchio perturbs q on the right: R exp(delta))
    dq_dx = np.zeros((nv, nx))
    dq_dx[0:3, lay.position] = R.T
    dq_dx[3:6, ia] = Jr
    dq_dx[6:, lay.joints] = np.eye(robot.n_joints)
    dv_dx = np.zeros((nv, nx))
    dv_dx[0:3, ia] = so3.skew(vlin) @ Jr          # d(exp(-d) R' p_dot) = [R' p_dot]x d
    dv_dx[0:3, il] = R.T
    dv_dx[3:6, iw] = np.eye(3)
    dv_dx[6:, lay.joint_rates] = np.eye(robot.n_joints)

    a, da_dx, da_du = chained_aba_derivatives(robot, q, v, u, dq_dx, dv_dx)

    A = np.zeros((nx, nx))
    B = np.zeros((nx, robot.nu))
    A[lay.position, il] = np.eye(3)
    A[lay.joints, lay.joint_rates] = np.eye(robot.n_joints)
    A[ia, ia] = so3.chart_rate_jacobian(phi, omega)
    A[ia, iw] = so3.right_jacobian_inverse(phi)

    acc = a[:3] + so3.cross(omega, vlin)
    dacc_dx = da_dx[0:3] + so3.skew(omega) @ dv_dx[0:3] - so3.skew(vlin) @ dv_dx[3:6]
    A[il] = R @ dacc_dx
    A[il, ia] -= R @ so3.skew(acc) @ Jr          # d(R exp(d) acc) = -R [acc]x d
    B[il] = R @ da_du[0:3]
    A[iw] = da_dx[3:6]
    B[iw] = da_du[3:6]
    A[lay.joint_rates] = da_dx[6:]
    B[lay.joint_rates] = da_du[6:]
    return A, B
