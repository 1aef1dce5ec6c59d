"""ZYX Euler angles (roll phi, pitch theta, yaw psi), the base attitude's 3-parameter form.

R = Rz(psi) Ry(theta) Rx(phi) maps body to world; the body angular velocity is
omega_b = E(phi, theta) d/dt[phi, theta, psi]. The form is singular at theta = +-pi/2 (E is singular
there), which scenes keep out of by bounding the pitch.
"""
from __future__ import annotations

import numpy as np


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _drx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[0.0, 0, 0], [0, -s, -c], [0, c, -s]])


def _dry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[-s, 0, c], [0, 0.0, 0], [-c, 0, -s]])


def _drz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[-s, -c, 0], [c, -s, 0], [0, 0, 0.0]])


def rotation(eul: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrix of ZYX Euler angles ``[roll, pitch, yaw]``."""
    return _rz(eul[2]) @ _ry(eul[1]) @ _rx(eul[0])


def rotation_derivatives(eul: np.ndarray) -> np.ndarray:
    """dR/d(roll), dR/d(pitch), dR/d(yaw) stacked as a (3, 3, 3) array."""
    rx, ry, rz = _rx(eul[0]), _ry(eul[1]), _rz(eul[2])
    return np.stack([rz @ ry @ _drx(eul[0]), rz @ _dry(eul[1]) @ rx, _drz(eul[2]) @ ry @ rx])


def euler_from_rotation(rot: np.ndarray) -> np.ndarray:
    """ZYX Euler angles of a rotation matrix (pitch in [-pi/2, pi/2])."""
    pitch = -np.arcsin(np.clip(rot[2, 0], -1.0, 1.0))
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def rate_matrix(eul: np.ndarray) -> np.ndarray:
    """E with omega_body = E @ euler_rates."""
    cr, sr, cp, sp = np.cos(eul[0]), np.sin(eul[0]), np.cos(eul[1]), np.sin(eul[1])
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def rate_matrix_derivatives(eul: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dE/d(roll), dE/d(pitch) (E does not depend on yaw)."""
    cr, sr, cp, sp = np.cos(eul[0]), np.sin(eul[0]), np.cos(eul[1]), np.sin(eul[1])
    d_roll = np.array([[0.0, 0.0, 0.0], [0.0, -sr, cr * cp], [0.0, -cr, -sr * cp]])
    d_pitch = np.array([[0.0, 0.0, -cp], [0.0, 0.0, -sr * sp], [0.0, 0.0, -cr * sp]])
    return d_roll, d_pitch


def rate_matrix_second_derivatives(eul: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d2E/d(roll)^2, d2E/d(roll)d(pitch), d2E/d(pitch)^2."""
    cr, sr, cp, sp = np.cos(eul[0]), np.sin(eul[0]), np.cos(eul[1]), np.sin(eul[1])
    rr = np.array([[0.0, 0.0, 0.0], [0.0, -cr, -sr * cp], [0.0, sr, -cr * cp]])
    rp = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -cr * sp], [0.0, 0.0, sr * sp]])
    pp = np.array([[0.0, 0.0, sp], [0.0, 0.0, -sr * cp], [0.0, 0.0, -cr * cp]])
    return rr, rp, pp


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
