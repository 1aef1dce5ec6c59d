"""An attitude as a scene or scenario file may give it, in any of three forms:

* ``[roll, pitch, yaw]``, or ``{rpy: [roll, pitch, yaw]}``: ZYX Euler angles [rad],
  R = Rz(yaw) Ry(pitch) Rx(roll) (the paper's; any pitch, the rotation is what counts);
* ``{quaternion: [x, y, z, w]}``: a unit quaternion (scalar last, as pinocchio and scipy; within
  1e-6 of unit length, then normalised);
* ``{rotation_vector: [rx, ry, rz]}``: axis times angle [rad].

:class:`AttitudeSpec` is the pydantic field (a bad entry raises a validation error naming the field
and the form); :meth:`AttitudeSpec.rotation` gives the body-to-world rotation matrix.
"""
from __future__ import annotations

import numpy as np
from pydantic import model_validator
from scipy.spatial.transform import Rotation

from .schema import Finite, Spec, Vec3

FORMS = ("rpy", "quaternion", "rotation_vector")
UNIT_TOLERANCE = 1e-6


class AttitudeSpec(Spec):
    """Exactly one of ``rpy``, ``quaternion``, ``rotation_vector`` (a plain 3-list reads as rpy)."""

    rpy: Vec3 | None = None
    quaternion: tuple[Finite, Finite, Finite, Finite] | None = None
    rotation_vector: Vec3 | None = None

    @model_validator(mode="before")
    @classmethod
    def _plain_list_is_rpy(cls, value):
        if isinstance(value, (list, tuple)):
            return {"rpy": value}
        return value

    @model_validator(mode="after")
    def _one_form(self):
        given = [f for f in FORMS if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(FORMS)} (got {', '.join(given) or 'none'})")
        if self.quaternion is not None:
            norm = float(np.linalg.norm(self.quaternion))
            if abs(norm - 1.0) > UNIT_TOLERANCE:
                raise ValueError(f"quaternion [x, y, z, w] must have unit length (|q| = {norm:.6g})")
        return self

    @classmethod
    def identity(cls) -> "AttitudeSpec":
        return cls(rpy=(0.0, 0.0, 0.0))

    def rotation(self) -> np.ndarray:
        """The body-to-world rotation matrix."""
        if self.rpy is not None:
            roll, pitch, yaw = self.rpy
            return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        if self.quaternion is not None:
            return Rotation.from_quat(np.asarray(self.quaternion) / np.linalg.norm(self.quaternion)).as_matrix()
        return Rotation.from_rotvec(self.rotation_vector).as_matrix()

    def rotation_vector_hint(self) -> np.ndarray | None:
        """The rotation vector as written (a half turn's direction), else None."""
        return None if self.rotation_vector is None else np.asarray(self.rotation_vector, dtype=float)
