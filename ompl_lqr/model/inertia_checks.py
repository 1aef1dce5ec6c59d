"""Physical validity of a robot at load time, naming the link: every URDF link's mass and inertia
(read from the file, before pinocchio merges fixed links), then every moving body pinocchio built.

A rigid body's rotational inertia about its centre of mass is symmetric positive semi-definite and
its principal moments obey the triangle inequality (I1 <= I2 + I3, for every ordering); a body the
dynamics moves must have mass > 0 and a positive definite inertia, or the mass matrix is singular
(pinocchio would return NaN, the LQR "not stabilisable"). pinocchio accepts such files as they are.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import RobotFileError

MAX_URDF_BYTES = 8 * 2**20
REL_TOL = 1e-9
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def check_urdf_links(path: Path) -> None:
    """Each ``<link><inertial>`` of the URDF at ``path``: mass finite and >= 0, inertia finite,
    symmetric positive semi-definite and obeying the triangle inequality."""
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise RobotFileError(path.name, f"{size / 2**20:.1f} MiB", f"URDF larger than {MAX_URDF_BYTES // 2**20} MiB")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(path.name, str(path), f"malformed URDF ({exc})") from None
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{path.name}: link {link.get('name')!r}"
        mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
        mass = _number(mass_el.get("value") if mass_el is not None else None, f"{where} mass")
        if mass < 0:
            raise RobotFileError(f"{where} mass", mass, "a mass cannot be negative [kg]")
        if inertia_el is None:
            continue
        v = {k: _number(inertia_el.get(k, "0"), f"{where} inertia {k}") for k in INERTIA_KEYS}
        matrix = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                           [v["ixz"], v["iyz"], v["izz"]]])
        check_inertia(matrix, f"{where} inertia", definite=False)


def check_bodies(model, name: str) -> None:
    """Every moving body of a pinocchio model (a joint's links, fixed links merged in): mass > 0,
    inertia about the centre of mass positive definite and obeying the triangle inequality."""
    import pinocchio as pin

    for j in range(1, model.njoints):
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        where = f"{name}: link {links[0]!r}" if links else f"{name}: joint {model.names[j]!r}"
        if len(links) > 1:
            where += f" (with {', '.join(links[1:])} fixed to it)"
        inertia = model.inertias[j]
        if not (math.isfinite(inertia.mass) and inertia.mass > 0):
            raise RobotFileError(f"{where} mass", float(inertia.mass), "a moving body needs a mass > 0 [kg]")
        check_inertia(np.array(inertia.inertia), f"{where} inertia", definite=True)


def check_inertia(matrix: np.ndarray, field: str, *, definite: bool) -> None:
    """A rotational inertia about the centre of mass: symmetric, positive (semi-)definite, triangle inequality."""
    scale = max(float(np.max(np.abs(matrix))), 1e-300)
    shown = np.round(matrix, 9).tolist()
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=REL_TOL * scale):
        raise RobotFileError(field, shown, "an inertia matrix must be symmetric")
    moments = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    if moments[0] < -REL_TOL * scale or (definite and moments[0] <= REL_TOL * scale):
        kind = "positive definite" if definite else "positive semi-definite"
        raise RobotFileError(field, shown, f"not {kind} (principal moments {np.round(moments, 9).tolist()} kg m^2)")
    i1, i2, i3 = moments   # ascending: only I3 <= I1 + I2 can fail
    if i3 > (i1 + i2) + REL_TOL * scale:
        raise RobotFileError(field, shown, f"principal moments {np.round(moments, 9).tolist()} break the triangle "
                                           f"inequality ({i3:.6g} > {i1:.6g} + {i2:.6g}): no rigid body has them")


def _number(text, field: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise RobotFileError(field, text, "not a number") from None
    if not math.isfinite(value):
        raise RobotFileError(field, text, "must be finite")
    return value
