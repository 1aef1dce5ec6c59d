"""ZYX Euler angles (roll phi, pitch theta, yaw psi), the base attitude's 3-parameter form.

R = Rz(psi) Ry(theta) Rx(phi) maps body to world; the body angular velocity is
omega_b = E(phi, theta) d/dt[phi, theta, psi]. The form is singular at theta = +-pi/2 (E is singular
there), which scenes keep out of by bounding the pitch.

:func:`rotation` and :func:`rate_matrix` are the package's one R and one E: on a numpy (3,) or
(..., 3) array of angles (-> (..., 3, 3)) and on a CasADi SX/MX vector (-> a 3x3 expression, for
:mod:`.symbolic`). Hot loops that already hold the angles' cosines and sines (the plant's and the
planner's dynamics) take R's entries from :func:`rotation_entries`, the same arithmetic.
"""
from __future__ import annotations

from math import cos, sin

import numpy as np


def rotation_entries(cr, sr, cp, sp, cy, sy):
    """Rows of R = Rz(yaw) Ry(pitch) Rx(roll) from the cosines and sines of roll, pitch, yaw (floats,
    arrays or CasADi symbols alike)."""
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


def _rate_entries(cr, sr, cp, sp):
    return ((1.0, 0.0, -sp), (0.0, cr, sr * cp), (0.0, -sr, cr * cp))


def _is_casadi(value) -> bool:
    return type(value).__module__.startswith("casadi")


def _matrix(rows, like):
    """A 3x3 matrix of entries: a CasADi expression for symbols, else (..., 3, 3) numpy."""
    if _is_casadi(like):
        import casadi as ca

        return ca.vertcat(*(ca.horzcat(*row) for row in rows))
    shape = np.shape(like)[:-1]
    if not shape:                      # one set of angles: entries are floats
        return np.array(rows, dtype=float)
    out = np.empty(shape + (3, 3))
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            out[..., i, j] = entry
    return out


def _cos_sin(eul):
    if _is_casadi(eul):
        import casadi as ca

        return [ca.cos(eul[i]) for i in range(3)], [ca.sin(eul[i]) for i in range(3)], eul
    eul = np.asarray(eul, dtype=float)
    if eul.shape == (3,):              # scalar maths is ~3x faster than numpy calls on 3 numbers
        return [cos(a) for a in eul.tolist()], [sin(a) for a in eul.tolist()], eul
    c, s = np.cos(eul), np.sin(eul)
    return [c[..., i] for i in range(3)], [s[..., i] for i in range(3)], eul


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


def rotation(eul):
    """Body-to-world rotation matrix of ZYX Euler angles ``[roll, pitch, yaw]`` ((..., 3) -> (..., 3, 3))."""
    c, s, eul = _cos_sin(eul)
    return _matrix(rotation_entries(c[0], s[0], c[1], s[1], c[2], s[2]), eul)


def rotation_derivatives(eul: np.ndarray) -> np.ndarray:
    """dR/d(roll), dR/d(pitch), dR/d(yaw) stacked as a (3, 3, 3) array."""
    rx, ry, rz = _rx(eul[0]), _ry(eul[1]), _rz(eul[2])
    return np.stack([rz @ ry @ _drx(eul[0]), rz @ _dry(eul[1]) @ rx, _drz(eul[2]) @ ry @ rx])


GIMBAL_LOCK = 1e-9     # |cos(pitch)| below this: only roll -/+ yaw is defined (pitch = +-pi/2)


def euler_from_rotation(rot: np.ndarray) -> np.ndarray:
    """ZYX Euler angles of a rotation matrix (pitch in [-pi/2, pi/2]). At pitch = +-pi/2 (gimbal
    lock: the roll and yaw entries of the matrix vanish) roll is 0 and the yaw carries the turn, so
    the angles still give the rotation (to ~1e-9 at worst, at the threshold)."""
    pitch = -np.arcsin(np.clip(rot[2, 0], -1.0, 1.0))
    if np.hypot(rot[2, 1], rot[2, 2]) < GIMBAL_LOCK:
        return np.array([0.0, np.copysign(np.pi / 2, -rot[2, 0]), np.arctan2(-rot[0, 1], rot[1, 1])])
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def rate_matrix(eul):
    """E with omega_body = E @ euler_rates ((..., 3) -> (..., 3, 3); E does not depend on yaw)."""
    c, s, eul = _cos_sin(eul)
    return _matrix(_rate_entries(c[0], s[0], c[1], s[1]), eul)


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
