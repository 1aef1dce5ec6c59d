"""SO(3) maps for the singularity-free attitude form (``attitude="so3"``, docs/model.md).

The attitude is a rotation vector ``phi`` in the exponential chart about a chart centre ``C``:
R = C exp(phi) (body to world). Its kinematics with the body angular velocity omega are
``phi_dot = Jr(phi)^-1 omega`` (``Jr``: the right Jacobian of exp, exp(phi + d) ~= exp(phi) exp(Jr d)),
regular for |phi| < 2 pi; :func:`shadow` swaps phi for the other rotation vector of the same
rotation (length 2 pi - |phi|, opposite direction) once |phi| passes :data:`SHADOW_LIMIT`, so a
tumbling body never meets the chart's singularity (the rotation-vector analogue of the MRP shadow set).

Every function takes a numpy (3,) vector or a CasADi SX/MX vector (for :mod:`.symbolic`): the
trigonometric ratios switch to their Taylor series below |phi| = :data:`SERIES_BELOW` (exact to
~1e-17 there, and smooth, so CasADi's derivatives stay finite at phi = 0).
"""
from __future__ import annotations

from math import cos, pi, sin, sqrt, tan

import numpy as np
import pinocchio as pin

SERIES_BELOW = 0.1          # rad: below this |phi| the ratios use their series (no cancellation)
SHADOW_LIMIT = 1.5 * pi     # rad: a rotation vector longer than this is replaced by its shadow


def _is_casadi(value) -> bool:
    return type(value).__module__.startswith("casadi")


def _ratios(phi):
    """(t2, a, b, c, c1) of theta = |phi|: a = sin t / t, b = (1 - cos t) / t^2,
    c = 1/t^2 - (1 + cos t) / (2 t sin t) (the K^2 coefficient of Jr^-1), c1 = c'(t) / t."""
    if _is_casadi(phi):
        import casadi as ca

        t2 = ca.dot(phi, phi)
        t = ca.sqrt(ca.fmax(t2, SERIES_BELOW**2))        # the exact branch never sees t -> 0
        small = t2 < SERIES_BELOW**2
        exact = (ca.sin(t) / t, (1 - ca.cos(t)) / t2, *_c_exact(t, ca.tan, t2))
        series = _series(t2)
        return (t2, *(ca.if_else(small, s, e) for s, e in zip(series, exact)))
    t2 = float(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if t2 < SERIES_BELOW**2:
        return (t2, *_series(t2))
    t = sqrt(t2)
    return (t2, sin(t) / t, (1 - cos(t)) / t2, *_c_exact(t, tan, t2))


def _c_exact(t, tan_fn, t2):
    cot = 1.0 / tan_fn(0.5 * t)
    c = 1.0 / t2 - cot / (2.0 * t)
    c1 = -2.0 / (t2 * t2) + cot / (2.0 * t2 * t) + (1.0 + cot * cot) / (4.0 * t2)
    return c, c1


def _series(t2):
    a = 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72)))
    b = 0.5 - t2 / 24 * (1 - t2 / 30 * (1 - t2 / 56 * (1 - t2 / 90)))
    c = 1 / 12 + t2 / 720 + t2**2 / 30240 + t2**3 / 1209600
    c1 = 1 / 360 + t2 / 7560 + t2**2 / 201600
    return a, b, c, c1


def cross(a, b) -> np.ndarray:
    """a x b of two numpy 3-vectors (scalar arithmetic: several times faster than np.cross)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(v):
    """[v]x: skew(v) @ w = v x w (numpy or CasADi)."""
    if _is_casadi(v):
        import casadi as ca

        return ca.skew(v)
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _eye(like):
    if _is_casadi(like):
        import casadi as ca

        return ca.DM.eye(3)
    return np.eye(3)


def exp3(phi):
    """Rotation matrix exp([phi]x) (Rodrigues; pinocchio's ``exp3`` for numpy)."""
    if not _is_casadi(phi):
        return pin.exp3(np.asarray(phi, dtype=float))
    _, a, b, _, _ = _ratios(phi)
    K = skew(phi)
    return _eye(phi) + a * K + b * (K @ K)


def log3(R) -> np.ndarray:
    """The rotation vector of R with |phi| <= pi (pinocchio's ``log3``)."""
    return np.asarray(pin.log3(np.asarray(R, dtype=float)), dtype=float)


def right_jacobian(phi):
    """Jr(phi) = I - b K + ((1 - a) / t^2) K^2: exp(phi + d) ~= exp(phi) exp(Jr d)."""
    t2, _, b, _, _ = _ratios(phi)
    K = skew(phi)
    return _eye(phi) - b * K + _third(t2, phi) * (K @ K)


def _third(t2, phi):
    """(t - sin t) / t^3 (its series below SERIES_BELOW)."""
    series = 1 / 6 - t2 / 120 * (1 - t2 / 42 * (1 - t2 / 72 * (1 - t2 / 110)))
    if not _is_casadi(phi):
        if t2 < SERIES_BELOW**2:
            return series
        t = sqrt(t2)
        return (t - sin(t)) / (t2 * t)
    import casadi as ca

    t = ca.sqrt(ca.fmax(t2, SERIES_BELOW**2))
    return ca.if_else(t2 < SERIES_BELOW**2, series, (t - ca.sin(t)) / (t2 * t))


def right_jacobian_inverse(phi):
    """Jr(phi)^-1 = I + K/2 + c K^2 (regular for |phi| < 2 pi)."""
    _, _, _, c, _ = _ratios(phi)
    K = skew(phi)
    return _eye(phi) + 0.5 * K + c * (K @ K)


def chart_rate(phi, omega):
    """phi_dot = Jr(phi)^-1 omega: the chart's kinematics for body angular velocity omega."""
    if _is_casadi(phi) or _is_casadi(omega):
        import casadi as ca

        _, _, _, c, _ = _ratios(phi)
        pxw = ca.cross(phi, omega)
        return omega + 0.5 * pxw + c * ca.cross(phi, pxw)
    _, _, _, c, _ = _ratios(phi)
    p0, p1, p2 = (float(v) for v in phi)
    w0, w1, w2 = (float(v) for v in omega)
    a0, a1, a2 = p1 * w2 - p2 * w1, p2 * w0 - p0 * w2, p0 * w1 - p1 * w0      # phi x omega (scalar: np.cross is slow)
    return np.array([w0 + 0.5 * a0 + c * (p1 * a2 - p2 * a1), w1 + 0.5 * a1 + c * (p2 * a0 - p0 * a2),
                     w2 + 0.5 * a2 + c * (p0 * a1 - p1 * a0)])


def chart_rate_jacobian(phi, omega) -> np.ndarray:
    """d(Jr(phi)^-1 omega)/d(phi) (numpy), analytically: K^2 omega = phi (phi.omega) - omega |phi|^2."""
    phi, omega = np.asarray(phi, dtype=float), np.asarray(omega, dtype=float)
    _, _, _, c, c1 = _ratios(phi)
    k2w = phi * (phi @ omega) - omega * (phi @ phi)
    dk2w = np.outer(phi, omega) + (phi @ omega) * np.eye(3) - 2.0 * np.outer(omega, phi)
    return -0.5 * skew(omega) + c1 * np.outer(k2w, phi) + c * dk2w


def shadow(phi, limit: float = SHADOW_LIMIT) -> np.ndarray:
    """phi, or the other rotation vector of the same rotation when |phi| > ``limit``."""
    phi = np.asarray(phi, dtype=float)
    t = float(np.linalg.norm(phi))
    if t <= limit:
        return phi
    return phi * (1.0 - 2.0 * pi / t)


def nearest_rotation_vector(phi, near) -> np.ndarray:
    """The rotation vector of exp(phi) (phi + 2 pi k phi/|phi|) closest to ``near``: the branch a
    reference at ``near`` expects, so an error phi - near is never a 2 pi jump."""
    phi = np.asarray(phi, dtype=float)
    t = float(np.linalg.norm(phi))
    if t < 1e-12:
        return phi
    axis = phi / t
    cands = [axis * (t + 2 * pi * k) for k in (-1, 0, 1)]
    return min(cands, key=lambda p: float(np.linalg.norm(p - near)))


def geodesic(R0, R1, s, s_dot, s_ddot, hint=None):
    """Rest-to-rest slerp R(s) = R0 exp(s w), w = log3(R0' R1): rows of (R, omega, omega_dot) for
    progress s(t) with its rates (the body rate of a slerp is s_dot w, constant in direction). A
    half turn (|w| = pi, two shortest ways) turns the way of ``hint`` (a direction in R0's body frame)."""
    w = log3(np.asarray(R0).T @ np.asarray(R1))
    if hint is not None and abs(np.linalg.norm(w) - pi) < 1e-6 and float(w @ np.asarray(hint)) < 0:
        w = -w
    Rs = np.array([np.asarray(R0) @ pin.exp3(si * w) for si in np.atleast_1d(s)])
    return Rs, np.outer(s_dot, w), np.outer(s_ddot, w)


def exp3_entries(p0, p1, p2):
    """Rows of exp([phi]x) from the components (numpy arrays of rows or floats alike: the batched
    planner model's form)."""
    t2 = p0 * p0 + p1 * p1 + p2 * p2
    small = t2 < SERIES_BELOW**2
    t = np.sqrt(np.maximum(t2, SERIES_BELOW**2))
    sa, sb, _, _ = _series(t2)
    a = np.where(small, sa, np.sin(t) / t)
    b = np.where(small, sb, (1 - np.cos(t)) / np.maximum(t2, SERIES_BELOW**2))
    return ((1 - b * (p1 * p1 + p2 * p2), -a * p2 + b * p0 * p1, a * p1 + b * p0 * p2),
            (a * p2 + b * p0 * p1, 1 - b * (p0 * p0 + p2 * p2), -a * p0 + b * p1 * p2),
            (-a * p1 + b * p0 * p2, a * p0 + b * p1 * p2, 1 - b * (p0 * p0 + p1 * p1)))


def chart_rate_entries(p, w):
    """Jr(phi)^-1 omega from the components (tuples of arrays of rows or floats alike)."""
    t2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    t = np.sqrt(np.maximum(t2, SERIES_BELOW**2))
    c_exact, _ = _c_exact(t, np.tan, np.maximum(t2, SERIES_BELOW**2))
    c = np.where(t2 < SERIES_BELOW**2, _series(t2)[2], c_exact)
    a = (p[1] * w[2] - p[2] * w[1], p[2] * w[0] - p[0] * w[2], p[0] * w[1] - p[1] * w[0])
    return (w[0] + 0.5 * a[0] + c * (p[1] * a[2] - p[2] * a[1]),
            w[1] + 0.5 * a[1] + c * (p[2] * a[0] - p[0] * a[2]),
            w[2] + 0.5 * a[2] + c * (p[0] * a[1] - p[1] * a[0]))
