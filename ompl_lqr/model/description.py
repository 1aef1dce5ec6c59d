"""A robot's YAML description (``data/robots/<name>.yaml``): what a URDF cannot say.

Fields (unknown ones are refused)::

    name: astrobee_arm            # default: the file stem
    description: free text
    urdf: astrobee_arm.urdf       # required, relative to the YAML file
    end_effector: end_effector    # a URDF frame (default end_effector)
    collision_radius: 0.25        # the planners' ball about the base centre [m], finite and >= 0
    limits:                       # REQUIRED: actuator magnitudes, a number (every axis) or a list each;
      force: [1.5, 1.5, 1.5]      # N, body frame   } a group left out is unlimited
      torque: [0.5, 0.5, 0.5]     # N m, body frame }
      joint_torque: [0.5, 0.5]    # N m, one per arm joint
    # or, to fly with unlimited actuators on purpose:  limits: unlimited

``limits`` is required so that a forgotten section does not give unlimited actuators silently (a
URDF loaded without a description gets unlimited actuators and a warning). Every problem is a
:class:`~ompl_lqr.errors.RobotFileError` naming the file, the field and the value.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, RobotFileError
from ..yamlfile import read_mapping
from .limits import ActuatorLimits

FIELDS = ("name", "description", "urdf", "end_effector", "collision_radius", "limits")
LIMIT_GROUPS = ("force", "torque", "joint_torque")
UNLIMITED = "unlimited"


@dataclass(frozen=True)
class RobotDescription:
    """What a URDF cannot say: the end-effector frame, limits and the planners' collision radius.
    ``limits``: the group magnitudes as given (``{}`` for ``limits: unlimited``)."""

    name: str
    urdf: Path
    end_effector: str
    collision_radius: float
    limits: dict

    @classmethod
    def from_yaml(cls, path: str | Path) -> "RobotDescription":
        path = Path(path)
        doc = read_mapping(path, "robot description", "robot description", RobotFileError)
        where = path.name

        def fail(key: str, value, reason: str) -> RobotFileError:
            return RobotFileError(f"{where}: {key}", value, reason)

        unknown = sorted(set(doc) - set(FIELDS), key=str)
        if unknown:
            raise fail(str(unknown[0]), doc[unknown[0]], f"unknown field; allowed: {', '.join(FIELDS)}")
        for key in ("name", "description", "urdf", "end_effector"):
            if key in doc and not isinstance(doc[key], str):
                raise fail(key, doc[key], "must be a text")
        if "urdf" not in doc:
            raise fail("urdf", None, "missing: the robot's URDF file, relative to this file")
        urdf = (path.parent / doc["urdf"]).resolve()
        if not urdf.is_file():
            raise fail("urdf", doc["urdf"], f"no such file {urdf}")
        radius = doc.get("collision_radius", 0.25)
        if not _is_number(radius) or not math.isfinite(radius) or radius < 0:
            raise fail("collision_radius", radius, "must be a finite number >= 0 [m]")
        if "limits" not in doc:
            raise fail("limits", None, f"missing: give the actuator limits ({', '.join(LIMIT_GROUPS)}) "
                                       f"or 'limits: {UNLIMITED}' to fly without any")
        limits = doc["limits"]
        if limits == UNLIMITED:
            limits = {}
        elif not isinstance(limits, dict) or not limits:
            raise fail("limits", limits, f"must be a mapping of {', '.join(LIMIT_GROUPS)} or '{UNLIMITED}'")
        for key, value in limits.items():
            if key not in LIMIT_GROUPS:
                raise fail(f"limits.{key}", value, f"unknown limit group; allowed: {', '.join(LIMIT_GROUPS)}")
            values = value if isinstance(value, list) else [value]
            if not values or not all(_is_number(v) and math.isfinite(v) and v > 0 for v in values):
                raise fail(f"limits.{key}", value, "must be a number or a list of numbers, each finite and > 0")
        return cls(name=doc.get("name", path.stem), urdf=urdf, end_effector=doc.get("end_effector", "end_effector"),
                   collision_radius=float(radius), limits=dict(limits))

    def actuator_limits(self, layout) -> ActuatorLimits:
        """The limits on the robot's inputs (force, torque, joint torques); a group not given is unlimited."""
        sizes = {"force": 3, "torque": 3, "joint_torque": layout.n_joints}
        mags = []
        for key, n in sizes.items():
            value = self.limits.get(key)
            arr = np.full(n, np.inf) if value is None else np.atleast_1d(np.asarray(value, dtype=float))
            if arr.size == 1:
                arr = np.full(n, arr.item())
            if arr.size != n:
                raise RobotFileError(f"{self.name}: limits.{key}", value, f"needs {n} values (or one for all)")
            mags.append(arr)
        m = np.concatenate(mags)
        return ActuatorLimits(-m, m)


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_collision_radius(value, name: str) -> float:
    """A constructor's ``collision_radius``: finite and >= 0."""
    if not _is_number(value) or not math.isfinite(value) or value < 0:
        raise InputError(f"{name}: collision_radius", value, "must be a finite number >= 0 [m]")
    return float(value)
