"""Is an RK4 step of a given length stable for a robot? The numbers behind the integrator steps.

The open-loop arm dynamics of a free flyer have no springs or dampers: at rest every eigenvalue of
the linearisation is zero, and in motion the centrifugal / Coriolis coupling gives eigenvalues that
grow with the joint rates (|lambda| ~ c |q_dot|). A light arm (the real Astrobee's, docs/model.md)
is "stiff" in two ways: a joint torque gives a large joint acceleration (small effective inertia), so
one control step of saturated torque reaches high joint rates and with them fast eigenvalues; and a
discrete controller's joint modes are close to deadbeat. This module gives

* :func:`rk4_amplification` |R(z)|, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (RK4 on x' = lambda x, z = h lambda);
* :func:`rk4_step_limit`: the longest step h for which no eigenvalue grows faster under RK4 than
  under the exact flow, |R(h lambda)| <= max(1, |exp(h lambda)|) (2.785 / |lambda| on the negative real
  axis, 2 sqrt(2) / |lambda| on the imaginary one);
* :func:`effective_joint_inertia`, :func:`reachable_joint_rates`: how fast one control step of full
  joint torque spins each joint from rest, with the base free (tau_max dt / I_eff, I_eff = 1 / (M^-1)_jj);
* :func:`open_loop_eigenvalues` at given joint rates, and :func:`closed_loop_radius`: the spectral
  radius of the plant's one-control-step map (``substeps`` RK4 steps, input held) under a linear
  state feedback, i.e. what the simulator does with a discrete controller's gain.

``bench/step_stability.py`` prints the table quoted in docs/benchmarks.md; tests/test_step_stability.py
checks the shipped steps against it.
"""
from __future__ import annotations

import numpy as np

from .discretize import rk4_jacobians, rk4_step

_GRID = 4000   # steps tried between 0 and the search bound in rk4_step_limit


def rk4_amplification(z) -> np.ndarray:
    """|R(z)| of the classical RK4 step on x' = lambda x, z = h lambda (array-wise)."""
    z = np.asarray(z, dtype=complex)
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def rk4_step_limit(eigenvalues, tol: float = 1e-9) -> float:
    """The longest step h [s] with |R(h lambda)| <= max(1, |exp(h lambda)|) (1 + tol) for every
    eigenvalue (inf when all are zero). Searched on a fine grid up to 3 / max |lambda| (past RK4's
    region for every direction), so the first failing step is found to 0.1 %."""
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    lam = lam[np.abs(lam) > 1e-12]
    if lam.size == 0:
        return float("inf")
    hs = np.linspace(0.0, 3.0 / np.abs(lam).max(), _GRID + 1)[1:]
    z = hs[:, None] * lam[None, :]
    ok = (rk4_amplification(z) <= np.maximum(1.0, np.abs(np.exp(z))) * (1 + tol)).all(axis=1)
    return float(hs[-1]) if ok.all() else float(hs[np.argmin(ok)] - (hs[1] - hs[0]))


def effective_joint_inertia(robot, x) -> np.ndarray:
    """(n_joints,) I_eff = 1 / (M^-1)_jj [kg m^2]: the inertia a joint torque meets with the base free."""
    m_inv = np.linalg.inv(robot.mass_matrix(x))
    joints = slice(6, 6 + robot.n_joints)
    return 1.0 / np.diag(m_inv[joints, joints])


def reachable_joint_rates(robot, x, dt: float) -> np.ndarray:
    """(n_joints,) joint rates [rad/s] after one control step ``dt`` of full joint torque from rest."""
    tau_max = robot.limits.upper[6:6 + robot.n_joints]
    return tau_max * dt / effective_joint_inertia(robot, x)


def open_loop_eigenvalues(robot, x, joint_rates) -> np.ndarray:
    """Eigenvalues of the continuous linearisation df/dx at ``x`` with the joint rates set, u = 0."""
    x = np.array(x, dtype=float)
    x[robot.layout.joint_rates] = joint_rates
    A, _ = robot.jacobians(x, np.zeros(robot.nu))
    return np.linalg.eigvals(A)


def closed_loop_radius(plant, K, x0, u0, dt: float, substeps: int) -> float:
    """Spectral radius of the map x_k -> x_{k+1} of the plant (``substeps`` RK4 steps of dt /
    substeps, the input held) under u_k = u0 + K (x_k - x0), linearised at (x0, u0)."""
    h = dt / int(substeps)
    x = np.asarray(x0, dtype=float).copy()
    u = np.asarray(u0, dtype=float)
    J = np.eye(plant.nx)
    for _ in range(int(substeps)):
        Fx, Fu = rk4_jacobians(plant, x, u, h)
        J = Fx @ J + Fu @ K
        x = rk4_step(plant.f, x, u, h)
    return float(np.abs(np.linalg.eigvals(J)).max())
