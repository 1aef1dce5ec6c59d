"""Small systems used by the tests and examples: they run wherever the robot does."""
from __future__ import annotations

import numpy as np

from .system import DynamicsFunction


def double_integrator(dim: int = 3, mass: float = 1.0) -> DynamicsFunction:
    """x = [p (dim), p_dot (dim)], u = force (dim): p_ddot = u / mass."""
    A = np.zeros((2 * dim, 2 * dim))
    A[:dim, dim:] = np.eye(dim)
    B = np.zeros((2 * dim, dim))
    B[dim:] = np.eye(dim) / mass
    return DynamicsFunction(lambda x, u: A @ x + B @ u, 2 * dim, dim,
                            jacobians=lambda x, u: (A, B), name=f"double_integrator_{dim}d")


def planar_rigid_body(mass: float = 7.0, inertia: float = 0.11) -> DynamicsFunction:
    """A rigid body in the plane pushed by body-frame forces.

    x = [px, py, theta, px_dot, py_dot, theta_dot], u = [Fx_body, Fy_body, torque].
    Nonlinear through the rotation of the body-frame force.
    """
    def f(x, u):
        c, s = np.cos(x[2]), np.sin(x[2])
        return np.array([x[3], x[4], x[5], (c * u[0] - s * u[1]) / mass, (s * u[0] + c * u[1]) / mass,
                         u[2] / inertia])

    def jac(x, u):
        c, s = np.cos(x[2]), np.sin(x[2])
        A = np.zeros((6, 6))
        A[0:3, 3:6] = np.eye(3)
        A[3, 2] = (-s * u[0] - c * u[1]) / mass
        A[4, 2] = (c * u[0] - s * u[1]) / mass
        B = np.zeros((6, 3))
        B[3, 0:2] = [c / mass, -s / mass]
        B[4, 0:2] = [s / mass, c / mass]
        B[5, 2] = 1.0 / inertia
        return A, B

    return DynamicsFunction(f, 6, 3, jacobians=jac, name="planar_rigid_body")
