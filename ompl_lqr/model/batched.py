"""Vectorised dynamics for the planner: many states stepped in one numpy call.

The planner rolls out many LQR closed loops at once (every candidate parent, every rewiring), so
it needs ``f_batch(X (m, n), U (m, nu)) -> (m, n)``. :func:`batched_dynamics` gives one for any
:class:`~ompl_lqr.model.system.System`:

* :class:`LockedArmBase`: the Astrobee base with the arm held at a fixed configuration. With the
  arm locked the robot is one rigid body, whose 6x6 spatial inertia M (pinocchio's CRBA of the
  reduced free-flyer model, ``pin.buildReducedModel``) is constant in the body frame, so
  a = M^-1 (F - v x* M v) batches over any number of states. The state is the paper's 12 base states
  [p, ZYX Euler, p_dot, Euler rates], or for a so3 robot [p, phi, p_dot, omega] (rotation vector
  about the robot's chart centre, body angular velocity); the input the body force and torque.
* :class:`AffineBatch`: a system whose f is affine (x_dot = A x + B u + c), e.g. the double
  integrator; detected by :func:`batched_dynamics`.
* :class:`LoopBatch`: any other system, one ``f`` call per row (correct, slow).
"""
from __future__ import annotations

import math

import numpy as np

from . import so3
from .rotations import rotation_entries
from .state_map import StateMap


class AffineBatch:
    """x_dot = A x + B u + c for many rows at once."""

    def __init__(self, A: np.ndarray, B: np.ndarray, c: np.ndarray):
        self.A, self.B, self.c = np.asarray(A, float), np.asarray(B, float), np.asarray(c, float)
        self.nx, self.nu = self.B.shape

    def f_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        return X @ self.A.T + U @ self.B.T + self.c

    def f(self, x, u) -> np.ndarray:
        return self.f_batch(np.asarray(x, float)[None], np.asarray(u, float)[None])[0]

    def jacobians(self, x, u):
        return self.A, self.B


class LoopBatch:
    """Any :class:`System`, one call per row."""

    def __init__(self, system):
        self.system, self.nx, self.nu = system, system.nx, system.nu

    def f_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        return np.array([self.system.f(x, u) for x, u in zip(X, U)]).reshape(X.shape)

    def f(self, x, u):
        return self.system.f(x, u)

    def jacobians(self, x, u):
        return self.system.jacobians(x, u)


class ProjectedSystem:
    """The planned coordinates of a bigger system: the others are held at ``x_fixed``/``u_fixed``
    (``planned``, ``inputs``, ``x_fixed``, ``u_fixed``: a :class:`~.state_map.StateMap`, kept as
    :attr:`state_map`).

    Only for systems without a dedicated reduced model: the held coordinates' own dynamics are
    ignored (their rates are not integrated)."""

    def __init__(self, system, planned, inputs, x_fixed, u_fixed):
        self.system = system
        self.state_map = StateMap(planned, inputs, x_fixed, u_fixed)
        self.nx, self.nu = self.state_map.states.size, self.state_map.inputs.size

    def _embed(self, x, u):
        return self.state_map.embed(x), self.state_map.embed_inputs(u)

    def f(self, x, u):
        return self.state_map.project(self.system.f(*self._embed(x, u)))

    def f_batch(self, X, U):
        return np.array([self.f(x, u) for x, u in zip(X, U)]).reshape(X.shape)

    def jacobians(self, x, u):
        A, B = self.system.jacobians(*self._embed(x, u))
        states, inputs = self.state_map.states, self.state_map.inputs
        return A[np.ix_(states, states)], B[np.ix_(states, inputs)]


class LockedArmBase:
    """The free-flyer base with its arm locked at ``joints``: 12 states, 6 inputs, vectorised.

    ``M`` is the 6x6 spatial inertia of the whole (rigid) robot about the base frame origin, in the
    base frame, with pinocchio's ordering (linear first)."""

    nx, nu = 12, 6

    def __init__(self, robot, joints=None):
        import pinocchio as pin

        model = robot.pin_model
        q = pin.neutral(model)
        if joints is not None:
            q[7:] = np.asarray(joints, float)
        locked = list(range(2, model.njoints))
        reduced = pin.buildReducedModel(model, locked, q) if locked else pin.Model(model)
        reduced.gravity = pin.Motion.Zero()
        self.reduced_model = reduced
        data = reduced.createData()
        M = pin.crba(reduced, data, pin.neutral(reduced))
        self.M = np.triu(M) + np.triu(M, 1).T
        self.Minv = np.linalg.inv(self.M)
        self.joints = np.array(q[7:])
        self._lists = (self.M.tolist(), self.Minv.tolist())   # indexed [i][j] per component
        self.so3 = robot.layout.attitude_form == "so3"
        self.chart_centre = robot.chart_centre.tolist() if self.so3 else None

    def f_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        # Written per component on (m,) columns: numpy's cross/einsum/solve cost more than the
        # arithmetic at these sizes.
        X = np.asarray(X, float)
        U = np.asarray(U, float)
        xs, us = tuple(X[:, i] for i in range(12)), tuple(U[:, i] for i in range(6))
        out = np.empty_like(X)
        out[:, 0:6] = X[:, 6:12]
        if self.so3:
            rates = self._rates_so3(xs, us, self.chart_centre, *self._lists)
            for i, r in enumerate(so3.chart_rate_entries(xs[3:6], xs[9:12])):
                out[:, 3 + i] = r
        else:
            rates = self._rates(xs, us, np.cos, np.sin, *self._lists)
        for i, r in enumerate(rates):
            out[:, 6 + i] = r
        return out

    def f(self, x, u) -> np.ndarray:
        """One state: the same component formulas on Python floats (a flight steps one state at a
        time, where numpy's per-call cost would dominate)."""
        xs = [float(v) for v in np.asarray(x, float).reshape(12)]
        us = [float(v) for v in np.asarray(u, float).reshape(6)]
        if self.so3:
            coords = xs[6:9] + [float(r) for r in so3.chart_rate_entries(xs[3:6], xs[9:12])]
            return np.array(coords + [float(r) for r in self._rates_so3(xs, us, self.chart_centre, *self._lists)])
        return np.array(xs[6:] + list(self._rates(xs, us, math.cos, math.sin, *self._lists)))

    @staticmethod
    def _rates(x, u, cos, sin, M, Minv) -> tuple:
        """The 6 second-order rates (p_ddot, Euler accelerations) from the state and input components
        (arrays of rows or floats alike; ``M``/``Minv`` as nested lists)."""
        cr, sr = cos(x[3]), sin(x[3])
        cp, sp = cos(x[4]), sin(x[4])
        cy, sy = cos(x[5]), sin(x[5])
        R = rotation_entries(cr, sr, cp, sp, cy, sy)
        pd = (x[6], x[7], x[8])
        rd, ptd, yd = x[9], x[10], x[11]
        vl = tuple(R[0][i] * pd[0] + R[1][i] * pd[1] + R[2][i] * pd[2] for i in range(3))  # R' p_dot
        w = (rd - sp * yd, cr * ptd + sr * cp * yd, -sr * ptd + cr * cp * yd)             # E eta_dot
        acc, a = _body_acceleration(vl, w, u, M, Minv)
        # E_dot eta_dot (E_dot = dE/droll roll_dot + dE/dpitch pitch_dot)
        e0 = -cp * ptd * yd
        e1 = rd * (-sr * ptd + cr * cp * yd) - ptd * sr * sp * yd
        e2 = rd * (-cr * ptd - sr * cp * yd) - ptd * cr * sp * yd
        b0, b1, b2 = a[3] - e0, a[4] - e1, a[5] - e2
        tp = sp / cp
        return (R[0][0] * acc[0] + R[0][1] * acc[1] + R[0][2] * acc[2],
                R[1][0] * acc[0] + R[1][1] * acc[1] + R[1][2] * acc[2],
                R[2][0] * acc[0] + R[2][1] * acc[1] + R[2][2] * acc[2],
                b0 + sr * tp * b1 + cr * tp * b2,          # E^-1 in closed form
                cr * b1 - sr * b2,
                (sr * b1 + cr * b2) / cp)

    @staticmethod
    def _rates_so3(x, u, C, M, Minv) -> tuple:
        """The so3 form's 6 second-order rates (p_ddot, omega_dot); R = C exp(phi)."""
        E = so3.exp3_entries(x[3], x[4], x[5])
        R = tuple(tuple(C[i][0] * E[0][j] + C[i][1] * E[1][j] + C[i][2] * E[2][j] for j in range(3))
                  for i in range(3))
        pd = (x[6], x[7], x[8])
        vl = tuple(R[0][i] * pd[0] + R[1][i] * pd[1] + R[2][i] * pd[2] for i in range(3))  # R' p_dot
        acc, a = _body_acceleration(vl, (x[9], x[10], x[11]), u, M, Minv)
        return (R[0][0] * acc[0] + R[0][1] * acc[1] + R[0][2] * acc[2],
                R[1][0] * acc[0] + R[1][1] * acc[1] + R[1][2] * acc[2],
                R[2][0] * acc[0] + R[2][1] * acc[1] + R[2][2] * acc[2], a[3], a[4], a[5])

    def jacobians(self, x, u, eps: float = 1e-6):
        """Central differences, all 2 (n + m) perturbations in one batched call."""
        return batched_fd_jacobians(self.f_batch, np.asarray(x, float), np.asarray(u, float), eps)


def batched_fd_jacobians(f_batch, x: np.ndarray, u: np.ndarray, eps: float = 1e-6):
    n, m = x.size, u.size
    hx = eps * np.maximum(1.0, np.abs(x))
    hu = eps * np.maximum(1.0, np.abs(u))
    X = np.repeat(x[None], 2 * (n + m), axis=0)
    U = np.repeat(u[None], 2 * (n + m), axis=0)
    idx = np.arange(n)
    X[idx, idx] += hx
    X[n + idx, idx] -= hx
    jdx = np.arange(m)
    U[2 * n + jdx, jdx] += hu
    U[2 * n + m + jdx, jdx] -= hu
    F = f_batch(X, U)
    A = ((F[:n] - F[n:2 * n]) / (2 * hx[:, None])).T
    B = ((F[2 * n:2 * n + m] - F[2 * n + m:]) / (2 * hu[:, None])).T
    return A, B


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _body_acceleration(vl, w, u, M, Minv) -> tuple[tuple, tuple]:
    """The rigid body's (a_lin + w x v_lin, a) for body velocity (vl, w) and body wrench u:
    a = M^-1 (u - v x* M v) (components: rows or floats alike)."""
    v = tuple(vl) + tuple(w)
    h = tuple(sum(M[i][j] * v[j] for j in range(6) if M[i][j] != 0.0) for i in range(6))
    hl, ha = h[:3], h[3:]
    wxhl, vxhl, wxha = _cross(w, hl), _cross(vl, hl), _cross(w, ha)
    rhs = [u[i] - wxhl[i] for i in range(3)] + [u[3 + i] - vxhl[i] - wxha[i] for i in range(3)]
    a = tuple(sum(Minv[i][j] * rhs[j] for j in range(6)) for i in range(6))
    wxv = _cross(w, vl)
    return tuple(a[i] + wxv[i] for i in range(3)), a


def batched_dynamics(system, *, check_affine: bool = True, rng_seed: int = 0):
    """An object with ``f_batch``, ``f``, ``jacobians``, ``nx``, ``nu`` for ``system``."""
    if hasattr(system, "f_batch"):
        return system
    if check_affine:
        affine = _as_affine(system, np.random.default_rng(rng_seed))
        if affine is not None:
            return affine
    return LoopBatch(system)


def _as_affine(system, rng) -> AffineBatch | None:
    """An :class:`AffineBatch` if the Jacobians are the same at three random points and f is affine."""
    pts = [(rng.normal(size=system.nx), rng.normal(size=system.nu)) for _ in range(3)]
    jac = [system.jacobians(x, u) for x, u in pts]
    A, B = (np.asarray(m, float) for m in jac[0])
    if not all(np.allclose(a, A, atol=1e-9) and np.allclose(b, B, atol=1e-9) for a, b in jac[1:]):
        return None
    c = system.f(*pts[0]) - A @ pts[0][0] - B @ pts[0][1]
    for x, u in pts[1:]:
        if not np.allclose(system.f(x, u), A @ x + B @ u + c, atol=1e-9):
            return None
    return AffineBatch(A, B, c)
